//! The renderer: per-pixel area averages of the scene's albedo through the
//! camera model, then lighting, optical blur and sensor noise.
//!
//! # Pipeline
//! 1. **Geometry.** Pixel `(u, v)` covers `[u − ½, u + ½] × [v − ½, v + ½]`;
//!    its footprint is that square mapped through the camera's [`RayMap`]
//!    (the ray at the centre plus the local Jacobian), and its value is the
//!    mean albedo over the footprint of the nearest surfaces. A footprint
//!    that provably sees one object only (its four corner rays hit the
//!    object's convex extent, and every other object is farther at all four
//!    corners — inverse depth is linear in the ray, so that holds over the
//!    whole footprint — or lies wholly beside it) is shaded exactly: with one
//!    sample when the corners share one convex constant-albedo cell, else by
//!    cutting the footprint along the material's cell boundaries and summing
//!    the pieces' areas ([`crate::coverage`]); this is how every marker and
//!    chessboard edge is rendered, free of sampling noise. A footprint that
//!    sees one object with a smooth albedo (the table's texture, no edges)
//!    takes a 2 × 2 Gauss–Legendre rule (exact for albedos cubic across the
//!    pixel; well below 0.01 gray levels for the table). Pixels where object
//!    outlines cross (object edges, occlusion edges, the background's edge)
//!    take `edge_samples_per_axis²` jittered stratified samples. A ray that
//!    hits nothing sees the background albedo. Without `adaptive`, every
//!    pixel takes `samples_per_axis²` jittered samples.
//! 2. **Lighting.** `gain · illumination(p) · albedo + offset`, with `p` the
//!    table-frame point seen at the pixel centre and a smooth illumination
//!    gradient across the table.
//! 3. **Optics.** A Gaussian point-spread function of `psf_sigma_px`.
//! 4. **Sensor.** Gaussian read noise plus shot noise of standard deviation
//!    `shot_noise · √signal`, then rounding to 8 bits.

use image::{GrayImage, RgbImage};
use nalgebra::{Matrix2, Point3, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::band::Cover;
use crate::coverage;
use crate::ray_map::{RayMap, TILE_SIZE};
use crate::scene::{Hit, PlanarObject, Scene, SceneView};
use crate::DatasetError;
use geometry::Pose;

/// A smooth illumination field over the table:
/// `1 + max_deviation · tanh(gradient · (p − centre) / max_deviation)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Illumination {
    /// Table-frame (x, y) where the illumination is 1.
    pub centre: [f64; 2],
    /// Relative change per metre along table x and y.
    pub gradient_per_m: [f64; 2],
    /// The largest relative deviation from 1 (0.15 for ±15 %).
    pub max_deviation: f64,
}

impl Illumination {
    /// Light that is the same everywhere.
    pub fn uniform() -> Illumination {
        Illumination {
            centre: [0.0, 0.0],
            gradient_per_m: [0.0, 0.0],
            max_deviation: 0.15,
        }
    }

    /// The relative illumination at a table-frame point.
    pub fn factor(&self, point: &Point3<f64>) -> f64 {
        let linear = self.gradient_per_m[0] * (point.x - self.centre[0])
            + self.gradient_per_m[1] * (point.y - self.centre[1]);
        if self.max_deviation <= 0.0 {
            return 1.0;
        }
        1.0 + self.max_deviation * (linear / self.max_deviation).tanh()
    }
}

/// How to render one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSettings {
    /// Without `adaptive`: jittered stratified supersamples per pixel along
    /// each axis (S; S² per pixel) for every pixel.
    pub samples_per_axis: u32,
    /// With `adaptive`: supersamples per axis for the pixels where object
    /// outlines cross (object edges, occlusion edges, the background's edge).
    pub edge_samples_per_axis: u32,
    /// Shade exactly where possible (see the module documentation): one
    /// sample for a pixel that provably sees one constant-albedo cell,
    /// analytic area integration for one that sees one object with a
    /// piecewise-constant albedo (marker and chessboard edges), a 2 × 2
    /// Gauss–Legendre rule for one object with a smooth albedo; supersampling
    /// only where object outlines cross. Without it, every pixel is
    /// supersampled.
    pub adaptive: bool,
    /// Gray levels of albedo 1 under illumination 1.
    pub gain: f64,
    /// Gray levels added everywhere (black level, ambient light).
    pub offset: f64,
    /// The light across the table.
    pub illumination: Illumination,
    /// Albedo seen by rays that hit no object.
    pub background_albedo: f32,
    /// Standard deviation of the Gaussian point-spread function, pixels
    /// (0: none).
    pub psf_sigma_px: f64,
    /// Standard deviation of the read noise, gray levels (0: none).
    pub read_noise: f64,
    /// Shot noise: its standard deviation is `shot_noise · √signal` gray
    /// levels (0: none).
    pub shot_noise: f64,
    /// Seeds the sensor noise.
    pub seed: u64,
    /// Seeds the jitter of the supersamples.
    pub jitter_seed: u64,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            samples_per_axis: 4,
            edge_samples_per_axis: 8,
            adaptive: true,
            gain: 200.0,
            offset: 8.0,
            illumination: Illumination::uniform(),
            background_albedo: 0.25,
            psf_sigma_px: 0.8,
            read_noise: 2.0,
            shot_noise: 0.15,
            seed: 0,
            jitter_seed: 0,
        }
    }
}

/// A linear (floating-point) gray image, row-major, in gray levels.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width × height` values, row-major.
    pub data: Vec<f32>,
}

impl LinearImage {
    /// The value of pixel `(u, v)`.
    pub fn get(&self, u: u32, v: u32) -> f32 {
        self.data[(v * self.width + u) as usize]
    }
}

/// Counts of how pixels were shaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RenderStats {
    /// Pixels shaded exactly: one sample in one constant-albedo cell (or
    /// background only), or analytic area integration over one object.
    pub exact_pixels: u64,
    /// Pixels seeing one object with a smooth albedo (the table texture),
    /// shaded by a 2 × 2 Gauss–Legendre rule.
    pub smooth_pixels: u64,
    /// Pixels shaded by jittered supersampling (object outlines, occlusion
    /// edges; everything without `adaptive`).
    pub supersampled_pixels: u64,
}

/// Renders the geometry and lighting (steps 1–2): gray levels before blur
/// and noise.
pub fn render_linear(
    scene: &Scene,
    rays: &RayMap,
    table_from_camera: &Pose,
    settings: &RenderSettings,
) -> Result<(LinearImage, RenderStats), DatasetError> {
    render_linear_channel(scene, rays, table_from_camera, settings, None)
}

/// Renders the geometry and lighting of one colour channel (0 red, 1 green,
/// 2 blue: the albedo times the object's `color[channel]`), or of the gray
/// albedo (`None`).
fn render_linear_channel(
    scene: &Scene,
    rays: &RayMap,
    table_from_camera: &Pose,
    settings: &RenderSettings,
    channel: Option<usize>,
) -> Result<(LinearImage, RenderStats), DatasetError> {
    if scene.objects.len() > usize::from(u16::MAX) {
        return Err(DatasetError::invalid(
            "scene",
            format!("{} objects (at most {})", scene.objects.len(), u16::MAX),
        ));
    }
    for (name, samples) in [
        ("samples_per_axis", settings.samples_per_axis),
        ("edge_samples_per_axis", settings.edge_samples_per_axis),
    ] {
        if samples == 0 || samples > 64 {
            return Err(DatasetError::invalid(name, format!("{samples} (1 to 64)")));
        }
    }
    let view = SceneView::new(scene, table_from_camera);
    let candidates = tile_candidates(&view, rays);
    let (width, height) = (rays.width(), rays.height());
    let (tiles_x, _) = rays.tiles();
    let mut data = vec![0.0f32; width as usize * height as usize];
    let context = PixelContext {
        view: &view,
        rays,
        settings,
        jitter_seed: splitmix64(settings.jitter_seed ^ 0x6a09_e667_f3bc_c908),
        channel,
    };
    let (exact, smooth) = data
        .par_chunks_mut(width as usize)
        .enumerate()
        .map(|(v, row)| {
            let v = v as u32;
            let (mut exact, mut smooth) = (0u64, 0u64);
            for (u, value) in row.iter_mut().enumerate() {
                let u = u as u32;
                let tile = (v / TILE_SIZE) * tiles_x + u / TILE_SIZE;
                let (radiance, shading) = context.shade_pixel(&candidates[tile as usize], u, v);
                *value = radiance;
                exact += u64::from(shading == Shading::Exact);
                smooth += u64::from(shading == Shading::Smooth);
            }
            (exact, smooth)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    let total = u64::from(width) * u64::from(height);
    Ok((
        LinearImage {
            width,
            height,
            data,
        },
        RenderStats {
            exact_pixels: exact,
            smooth_pixels: smooth,
            supersampled_pixels: total - exact - smooth,
        },
    ))
}

/// Renders a frame through the whole pipeline (geometry, lighting, blur,
/// noise, 8-bit quantisation).
pub fn render(
    scene: &Scene,
    rays: &RayMap,
    table_from_camera: &Pose,
    settings: &RenderSettings,
) -> Result<GrayImage, DatasetError> {
    let (linear, _) = render_linear(scene, rays, table_from_camera, settings)?;
    let blurred = gaussian_blur(&linear, settings.psf_sigma_px);
    Ok(add_noise_and_quantise(&blurred, settings))
}

/// For every tile, the objects whose image may reach one of its samples.
fn tile_candidates(view: &SceneView<'_>, rays: &RayMap) -> Vec<Vec<u16>> {
    let bounds: Vec<Option<[f64; 4]>> = (0..view.scene.objects.len())
        .map(|index| view.normalised_bounds(index))
        .collect();
    let (tiles_x, tiles_y) = rays.tiles();
    (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|tile| {
            let tile_bounds = rays.tile_bounds(tile % tiles_x, tile / tiles_x);
            bounds
                .iter()
                .enumerate()
                .filter_map(|(index, object)| {
                    let object = (*object)?;
                    let overlaps = object[0] <= tile_bounds[2]
                        && object[2] >= tile_bounds[0]
                        && object[1] <= tile_bounds[3]
                        && object[3] >= tile_bounds[1];
                    overlaps.then_some(index as u16)
                })
                .collect()
        })
        .collect()
}

struct PixelContext<'a> {
    view: &'a SceneView<'a>,
    rays: &'a RayMap,
    settings: &'a RenderSettings,
    jitter_seed: u64,
    /// The colour channel rendered, or `None` for the gray albedo.
    channel: Option<usize>,
}

/// How a pixel was shaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shading {
    /// One constant-albedo cell (or only background), or exact area
    /// integration over one object's cells.
    Exact,
    /// One object with a smooth albedo: a 2 × 2 Gauss–Legendre rule.
    Smooth,
    /// Jittered stratified supersampling.
    Sampled,
}

/// What a pixel's footprint sees.
enum Footprint {
    /// One constant-albedo cell of one object, or only the background: one
    /// sample is exact.
    OneCell(f64),
    /// One object only (no other object can be seen anywhere in the
    /// footprint); the footprint's corners in the object's plane.
    OneObject([[f64; 2]; 4]),
    /// Object boundaries, occlusion edges or background.
    Mixed,
}

impl PixelContext<'_> {
    /// The albedo of `object` at local `(x, y)` in the rendered channel.
    #[inline]
    fn albedo_at(&self, object: &PlanarObject, x: f64, y: f64) -> f32 {
        let albedo = object.shade(x, y).albedo;
        match self.channel {
            None => albedo,
            Some(channel) => albedo * object.color[channel],
        }
    }

    /// The gray level of pixel `(u, v)` before blur and noise, and how it
    /// was shaded.
    fn shade_pixel(&self, candidates: &[u16], u: u32, v: u32) -> (f32, Shading) {
        let settings = self.settings;
        let centre = self.rays.ray(u, v);
        let centre_hit = self.view.first_hit_among(candidates, centre.x, centre.y);
        let illumination = match centre_hit {
            Some(hit) => {
                let point = self.view.table_from_camera
                    * Point3::new(centre.x * hit.depth, centre.y * hit.depth, hit.depth);
                settings.illumination.factor(&point)
            }
            None => 1.0,
        };
        let light = |albedo: f64| (settings.gain * illumination * albedo + settings.offset) as f32;
        let jacobian = self.rays.jacobian(u, v);
        let mut samples = settings.samples_per_axis;
        if settings.adaptive {
            match self.footprint(candidates, centre, &jacobian, centre_hit.as_ref()) {
                Footprint::OneCell(albedo) => return (light(albedo), Shading::Exact),
                Footprint::OneObject(quad) => {
                    if let Some(hit) = centre_hit {
                        if let Some(albedo) = self.integrate(hit.object, quad) {
                            return (light(albedo), Shading::Exact);
                        }
                        let albedo = self.smooth_mean(hit.object, centre, &jacobian);
                        return (light(albedo), Shading::Smooth);
                    }
                }
                Footprint::Mixed => samples = settings.edge_samples_per_axis,
            }
        }
        let albedo = self.supersample(candidates, centre, &jacobian, u, v, samples);
        (light(albedo), Shading::Sampled)
    }

    /// The mean of a smoothly varying albedo over a footprint that sees
    /// object `index` only: the 2 × 2 Gauss–Legendre product rule (offsets
    /// ±1/(2√3) of a pixel), exact for albedos cubic in each pixel axis.
    fn smooth_mean(&self, index: usize, centre: Vector2<f64>, jacobian: &Matrix2<f64>) -> f64 {
        let object = &self.view.scene.objects[index];
        let view_object = &self.view.objects[index];
        let offset = 0.5 / 3f64.sqrt();
        let mut sum = 0.0;
        for (du, dv) in [
            (-offset, -offset),
            (offset, -offset),
            (-offset, offset),
            (offset, offset),
        ] {
            let ray = centre + jacobian * Vector2::new(du, dv);
            let inverse_depth = view_object.inverse_depth(ray.x, ray.y);
            let local = view_object.local_at(ray.x, ray.y, inverse_depth);
            sum += f64::from(self.albedo_at(object, local[0], local[1]));
        }
        0.25 * sum
    }

    /// The mean albedo of `samples × samples` jittered stratified samples.
    fn supersample(
        &self,
        candidates: &[u16],
        centre: Vector2<f64>,
        jacobian: &Matrix2<f64>,
        u: u32,
        v: u32,
        samples: u32,
    ) -> f64 {
        if samples <= 1 {
            return self.albedo_of(self.view.first_hit_among(candidates, centre.x, centre.y));
        }
        let mut state = splitmix64(self.jitter_seed ^ (u64::from(v) << 32 | u64::from(u)));
        let inverse = 1.0 / f64::from(samples);
        let mut sum = 0.0f64;
        for sy in 0..samples {
            for sx in 0..samples {
                let jitter_x = unit_interval(&mut state);
                let jitter_y = unit_interval(&mut state);
                let du = (f64::from(sx) + jitter_x) * inverse - 0.5;
                let dv = (f64::from(sy) + jitter_y) * inverse - 0.5;
                let ray = centre + jacobian * Vector2::new(du, dv);
                let hit = self.view.first_hit_among(candidates, ray.x, ray.y);
                sum += self.albedo_of(hit);
            }
        }
        sum * inverse * inverse
    }

    fn albedo_of(&self, hit: Option<Hit>) -> f64 {
        match hit {
            Some(hit) => {
                let object = &self.view.scene.objects[hit.object];
                f64::from(self.albedo_at(object, hit.local[0], hit.local[1]))
            }
            None => f64::from(self.settings.background_albedo),
        }
    }

    /// The exact mean albedo over a footprint that sees object `index`
    /// only, when its material is piecewise constant.
    fn integrate(&self, index: usize, quad: [[f64; 2]; 4]) -> Option<f64> {
        let object = &self.view.scene.objects[index];
        let view_object = &self.view.objects[index];
        let mut bounds = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &quad {
            bounds = [
                bounds[0].min(p[0]),
                bounds[1].min(p[1]),
                bounds[2].max(p[0]),
                bounds[3].max(p[1]),
            ];
        }
        let mut lines = Vec::new();
        if !object.material.boundaries(bounds, &mut lines) {
            return None;
        }
        coverage::mean_albedo(
            quad,
            &lines,
            |x, y| self.albedo_at(object, x, y),
            |p| view_object.normalised_of_local(p),
        )
    }

    /// Classifies the footprint of the pixel whose centre ray hits `hit`
    /// (or nothing).
    ///
    /// The footprint is the parallelogram `centre + J·[−½, ½]²`. It sees
    /// only object O when its four corners hit O inside O's (convex) extent
    /// and every other candidate P is either farther than O at all four
    /// corners (inverse depth is linear in the ray, so then everywhere in
    /// the footprint) or in front of the camera with the footprint's image
    /// in P's plane wholly beyond one side of P's bounding rectangle. If the
    /// four corners also lie in one convex cell, so does the whole
    /// footprint. With no hit at the centre, the footprint sees only the
    /// background when every candidate passes the same test against
    /// "nothing" (behind the camera at all four corners, or beside).
    fn footprint(
        &self,
        candidates: &[u16],
        centre: Vector2<f64>,
        jacobian: &Matrix2<f64>,
        hit: Option<&Hit>,
    ) -> Footprint {
        let corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
            .map(|(du, dv)| centre + jacobian * Vector2::new(du, dv));
        let mut hit_inverse_depth = [0.0; 4];
        let mut quad = [[0.0; 2]; 4];
        let mut same_cell = true;
        let mut albedo = f64::from(self.settings.background_albedo);
        if let Some(hit) = hit {
            let object = &self.view.scene.objects[hit.object];
            let shade = object.shade(hit.local[0], hit.local[1]);
            albedo = f64::from(self.albedo_at(object, hit.local[0], hit.local[1]));
            same_cell = shade.cell.is_some();
            let view_object = &self.view.objects[hit.object];
            for (k, corner) in corners.iter().enumerate() {
                let inverse_depth = view_object.inverse_depth(corner.x, corner.y);
                if inverse_depth.is_nan() || inverse_depth <= 0.0 {
                    return Footprint::Mixed;
                }
                let local = view_object.local_at(corner.x, corner.y, inverse_depth);
                if !object.extent.contains(local[0], local[1]) {
                    return Footprint::Mixed;
                }
                if same_cell && object.material.shade(local[0], local[1]).cell != shade.cell {
                    same_cell = false;
                }
                hit_inverse_depth[k] = inverse_depth;
                quad[k] = local;
            }
            // An object with holes must be opaque over the whole footprint.
            if object.material.has_holes() {
                let (centre, radius) = enclosing_disc(&quad);
                if object.material.cover(centre, radius) != Cover::Opaque {
                    return Footprint::Mixed;
                }
            }
        }
        for &other in candidates {
            let other = other as usize;
            if hit.is_some_and(|hit| hit.object == other) {
                continue;
            }
            let other_object = &self.view.objects[other];
            let mut inverse_depth = [0.0; 4];
            for (k, corner) in corners.iter().enumerate() {
                inverse_depth[k] = other_object.inverse_depth(corner.x, corner.y);
            }
            // Farther than the hit object, or behind the camera, at all four
            // corners (with no hit, the reference inverse depth is 0).
            let behind = if hit.is_some() {
                (0..4).all(|k| inverse_depth[k] < hit_inverse_depth[k])
            } else {
                inverse_depth.iter().all(|&d| d <= 0.0)
            };
            if behind {
                continue;
            }
            if inverse_depth.iter().all(|&d| d > 0.0) {
                let locals: [[f64; 2]; 4] = std::array::from_fn(|k| {
                    other_object.local_at(corners[k].x, corners[k].y, inverse_depth[k])
                });
                let extent = &other_object.extent;
                let beside = locals.iter().all(|p| p[0] < extent.min[0])
                    || locals.iter().all(|p| p[0] > extent.max[0])
                    || locals.iter().all(|p| p[1] < extent.min[1])
                    || locals.iter().all(|p| p[1] > extent.max[1]);
                if beside {
                    continue;
                }
                // A band transparent over the whole footprint hides nothing.
                let material = &self.view.scene.objects[other].material;
                if material.has_holes() {
                    let (centre, radius) = enclosing_disc(&locals);
                    if material.cover(centre, radius) == Cover::Transparent {
                        continue;
                    }
                }
            }
            return Footprint::Mixed;
        }
        if same_cell {
            Footprint::OneCell(albedo)
        } else {
            Footprint::OneObject(quad)
        }
    }
}

/// A disc containing the quadrilateral `quad`: centred on its vertex mean.
fn enclosing_disc(quad: &[[f64; 2]; 4]) -> ([f64; 2], f64) {
    let centre = [
        0.25 * (quad[0][0] + quad[1][0] + quad[2][0] + quad[3][0]),
        0.25 * (quad[0][1] + quad[1][1] + quad[2][1] + quad[3][1]),
    ];
    let radius = quad
        .iter()
        .map(|p| (p[0] - centre[0]).hypot(p[1] - centre[1]))
        .fold(0.0, f64::max);
    // A hair more, so rounding never calls a partly covered disc uniform.
    (centre, radius * (1.0 + 1e-9) + 1e-12)
}

/// Renders a colour frame through the whole pipeline: each channel's
/// geometry and lighting (the objects' albedo times their `color`, the same
/// sample jitter in every channel), blur, and independent sensor noise per
/// channel (channel `c` seeded by `settings.seed` mixed with `c`).
pub fn render_rgb(
    scene: &Scene,
    rays: &RayMap,
    table_from_camera: &Pose,
    settings: &RenderSettings,
) -> Result<RgbImage, DatasetError> {
    let channels = render_linear_rgb(scene, rays, table_from_camera, settings)?;
    let mut quantised = Vec::with_capacity(3);
    for (channel, linear) in channels.iter().enumerate() {
        let blurred = gaussian_blur(linear, settings.psf_sigma_px);
        let channel_settings = RenderSettings {
            seed: splitmix64(
                settings.seed ^ 0x5851_f42d_4c95_7f2du64.wrapping_mul(channel as u64 + 1),
            ),
            ..settings.clone()
        };
        quantised.push(add_noise_and_quantise(&blurred, &channel_settings));
    }
    let (width, height) = (rays.width(), rays.height());
    let mut bytes = Vec::with_capacity(3 * width as usize * height as usize);
    for ((r, g), b) in quantised[0]
        .as_raw()
        .iter()
        .zip(quantised[1].as_raw())
        .zip(quantised[2].as_raw())
    {
        bytes.extend_from_slice(&[*r, *g, *b]);
    }
    Ok(RgbImage::from_raw(width, height, bytes).unwrap_or_else(|| RgbImage::new(width, height)))
}

/// The geometry and lighting of the red, green and blue channels (steps
/// 1–2 of the pipeline per channel).
pub fn render_linear_rgb(
    scene: &Scene,
    rays: &RayMap,
    table_from_camera: &Pose,
    settings: &RenderSettings,
) -> Result<[LinearImage; 3], DatasetError> {
    let mut channels = Vec::with_capacity(3);
    for channel in 0..3 {
        let (linear, _) =
            render_linear_channel(scene, rays, table_from_camera, settings, Some(channel))?;
        channels.push(linear);
    }
    let [r, g, b]: [LinearImage; 3] = channels
        .try_into()
        .map_err(|_| DatasetError::invalid("rgb", "three channels"))?;
    Ok([r, g, b])
}

/// Blurs with a Gaussian of standard deviation `sigma_px` (separable,
/// truncated at 4σ, borders clamped). `sigma_px ≤ 0` returns a copy.
pub fn gaussian_blur(image: &LinearImage, sigma_px: f64) -> LinearImage {
    if sigma_px.is_nan() || sigma_px <= 0.0 {
        return image.clone();
    }
    let radius = (4.0 * sigma_px).ceil() as i64;
    let mut weights: Vec<f32> = (-radius..=radius)
        .map(|i| (-(i as f64).powi(2) / (2.0 * sigma_px * sigma_px)).exp() as f32)
        .collect();
    let total: f32 = weights.iter().sum();
    for weight in &mut weights {
        *weight /= total;
    }
    let (width, height) = (image.width as usize, image.height as usize);
    let clamp = |i: i64, n: usize| i.clamp(0, n as i64 - 1) as usize;
    let mut horizontal = vec![0.0f32; width * height];
    horizontal
        .par_chunks_mut(width)
        .zip(image.data.par_chunks(width))
        .for_each(|(out, row)| {
            for (u, value) in out.iter_mut().enumerate() {
                let mut sum = 0.0f32;
                for (k, weight) in weights.iter().enumerate() {
                    sum += weight * row[clamp(u as i64 + k as i64 - radius, width)];
                }
                *value = sum;
            }
        });
    let mut vertical = vec![0.0f32; width * height];
    vertical
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(v, out)| {
            for (k, weight) in weights.iter().enumerate() {
                let source = clamp(v as i64 + k as i64 - radius, height);
                let row = &horizontal[source * width..(source + 1) * width];
                for (value, input) in out.iter_mut().zip(row) {
                    *value += weight * input;
                }
            }
        });
    LinearImage {
        width: image.width,
        height: image.height,
        data: vertical,
    }
}

/// Adds read and shot noise (seeded per row from `settings.seed`) and rounds
/// to 8 bits.
pub fn add_noise_and_quantise(image: &LinearImage, settings: &RenderSettings) -> GrayImage {
    let width = image.width as usize;
    let noisy = settings.read_noise > 0.0 || settings.shot_noise > 0.0;
    let mut bytes = vec![0u8; image.data.len()];
    bytes
        .par_chunks_mut(width)
        .zip(image.data.par_chunks(width))
        .enumerate()
        .for_each(|(v, (out, row))| {
            let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
            rng.set_stream(v as u64 + 1);
            for (byte, &signal) in out.iter_mut().zip(row) {
                let mut value = f64::from(signal);
                if noisy {
                    let variance = settings.read_noise * settings.read_noise
                        + settings.shot_noise * settings.shot_noise * value.max(0.0);
                    let normal: f64 = StandardNormal.sample(&mut rng);
                    value += variance.sqrt() * normal;
                }
                *byte = value.round().clamp(0.0, 255.0) as u8;
            }
        });
    // The buffer has exactly width × height bytes.
    GrayImage::from_raw(image.width, image.height, bytes)
        .unwrap_or_else(|| GrayImage::new(image.width, image.height))
}

/// SplitMix64: a fast, well-mixed 64-bit hash / generator step.
#[inline]
pub(crate) fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform number in `[0, 1)` from a SplitMix64 state.
#[inline]
fn unit_interval(state: &mut u64) -> f64 {
    *state = splitmix64(*state);
    (*state >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;
    use crate::scene::{Extent, PlanarObject};
    use crate::CameraModel;
    use nalgebra::{Matrix3, Translation3, UnitQuaternion};

    fn camera() -> (CameraModel, RayMap) {
        let camera = CameraModel::from_intrinsics(&rig::Intrinsics {
            image_width: 160,
            image_height: 120,
            camera_matrix: Matrix3::new(150.0, 0.0, 79.5, 0.0, 150.0, 59.5, 0.0, 0.0, 1.0),
            distortion: vec![-0.1, 0.02, 0.0, 0.0, 0.0],
            model: rig::DistortionModel::OpenCvPolynomial,
        })
        .expect("camera");
        let rays = RayMap::new(&camera).expect("rays");
        (camera, rays)
    }

    /// A black square on a white card on a gray table, seen from 1 m above.
    fn scene() -> Scene {
        let flat = |z: f64, yaw: f64| {
            Pose::from_parts(
                Translation3::new(0.0, 0.0, z),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            )
        };
        Scene {
            objects: vec![
                PlanarObject::new(
                    "table",
                    flat(0.0, 0.0),
                    Extent::centred(3.0, 3.0),
                    Material::Smooth(Box::new(crate::SmoothNoise::random(
                        &mut ChaCha8Rng::seed_from_u64(3),
                        [-1.5, -1.5, 1.5, 1.5],
                        0.5,
                        &[(0.3, 0.05), (0.1, 0.03)],
                    ))),
                ),
                PlanarObject::new(
                    "card",
                    flat(-0.001, 0.3),
                    Extent::centred(0.4, 0.3),
                    Material::Frame {
                        outer: [-0.2, -0.15, 0.2, 0.15],
                        border_m: 0.05,
                        border: 0.1,
                        interior: 0.9,
                    },
                ),
                PlanarObject::new(
                    "occluder",
                    flat(-0.3, -0.2),
                    Extent::ellipse(0.1, 0.07),
                    Material::Uniform { albedo: 0.3 },
                ),
            ],
        }
    }

    #[test]
    fn exact_shading_agrees_with_dense_supersampling() {
        let (_, rays) = camera();
        let scene = scene();
        let pose = Pose::from_parts(
            Translation3::new(0.02, -0.01, -1.0),
            UnitQuaternion::from_euler_angles(0.05, -0.03, 0.1),
        );
        // 32 × 32 jittered samples everywhere: sampling noise on an edge pixel
        // of about 0.003 of its contrast.
        let dense = RenderSettings {
            adaptive: false,
            samples_per_axis: 32,
            edge_samples_per_axis: 32,
            ..RenderSettings::default()
        };
        let (reference, reference_stats) =
            render_linear(&scene, &rays, &pose, &dense).expect("render");
        assert_eq!(reference_stats.exact_pixels, 0);
        let exact = RenderSettings {
            adaptive: true,
            ..dense.clone()
        };
        let (fast, stats) = render_linear(&scene, &rays, &pose, &exact).expect("render");
        assert!(stats.exact_pixels > 2_000, "{stats:?}");
        assert!(stats.smooth_pixels > 3_000, "{stats:?}");
        assert!(stats.supersampled_pixels > 100, "{stats:?}");
        let mut worst: f32 = 0.0;
        let mut total = 0.0f64;
        for (a, b) in reference.data.iter().zip(&fast.data) {
            worst = worst.max((a - b).abs());
            total += f64::from((a - b).abs());
        }
        let mean = total / reference.data.len() as f64;
        // Contrast 0.8 × gain 200 = 160 gray levels: 2.5 levels is 6σ of the
        // reference's own sampling noise on an edge pixel.
        assert!(worst < 2.5, "worst difference {worst} gray levels");
        assert!(mean < 0.02, "mean difference {mean} gray levels");
    }

    /// The test scene with a band (a planar object with holes) in front of
    /// the card and partly behind the occluder.
    fn band_scene() -> Scene {
        let mut scene = scene();
        let circles = [[-0.12, -0.08], [0.1, -0.09], [0.05, 0.1]]
            .map(|[x, y]| (nalgebra::Point2::new(x, y), 0.005));
        let centreline = band_shape::TautLoop::around(&circles, 0.004).expect("loop");
        let (low, high) = centreline.bounds();
        let bounds = [low.x, low.y, high.x, high.y];
        let mut band = PlanarObject::new(
            "band",
            Pose::translation(0.0, 0.0, -0.01),
            Extent::rectangle(
                [bounds[0] - 0.01, bounds[1] - 0.01],
                [bounds[2] + 0.01, bounds[3] + 0.01],
            ),
            Material::Band(Box::new(crate::band::BandPrint {
                centreline,
                half_width: 0.01,
                albedo: 0.8,
            })),
        );
        band.color = [1.0, 0.1, 0.1];
        scene.objects.push(band);
        scene
    }

    #[test]
    fn band_holes_are_exact_and_agree_with_dense_supersampling() {
        let (_, rays) = camera();
        let scene = band_scene();
        let pose = Pose::from_parts(
            Translation3::new(0.02, -0.01, -1.0),
            UnitQuaternion::from_euler_angles(0.05, -0.03, 0.1),
        );
        let dense = RenderSettings {
            adaptive: false,
            samples_per_axis: 32,
            edge_samples_per_axis: 32,
            ..RenderSettings::default()
        };
        let exact = RenderSettings {
            adaptive: true,
            ..dense.clone()
        };
        let (reference, _) = render_linear(&scene, &rays, &pose, &dense).expect("render");
        let (fast, stats) = render_linear(&scene, &rays, &pose, &exact).expect("render");
        assert!(stats.exact_pixels > 2_000, "{stats:?}");
        let mut worst: f32 = 0.0;
        let mut total = 0.0f64;
        for (a, b) in reference.data.iter().zip(&fast.data) {
            worst = worst.max((a - b).abs());
            total += f64::from((a - b).abs());
        }
        let mean = total / reference.data.len() as f64;
        assert!(worst < 2.5, "worst difference {worst} gray levels");
        assert!(mean < 0.03, "mean difference {mean} gray levels");
        // The band is visible (about 3 px wide) and its holes show the card.
        let without_band = Scene {
            objects: scene.objects[..3].to_vec(),
        };
        let (plain, _) = render_linear(&without_band, &rays, &pose, &exact).expect("render");
        let changed = plain
            .data
            .iter()
            .zip(&fast.data)
            .filter(|(a, b)| (*a - *b).abs() > 1e-3)
            .count();
        assert!(changed > 200 && changed < 3_000, "{changed} pixels changed");
        // Colour: red band channel unchanged by color 1, green darker.
        let [red, green, blue] = render_linear_rgb(&scene, &rays, &pose, &exact).expect("rgb");
        assert_eq!(red.data, fast.data);
        let darker = fast
            .data
            .iter()
            .zip(&green.data)
            .filter(|(gray, g)| **g < **gray - 10.0)
            .count();
        assert!(darker > 200, "{darker}");
        assert_eq!(green.data, blue.data);
    }

    #[test]
    fn gray_scene_in_colour_is_the_gray_rendering_in_every_channel() {
        let (_, rays) = camera();
        let scene = scene();
        let pose = Pose::translation(0.01, 0.0, -1.0);
        let settings = RenderSettings::default();
        let (gray, _) = render_linear(&scene, &rays, &pose, &settings).expect("render");
        let channels = render_linear_rgb(&scene, &rays, &pose, &settings).expect("rgb");
        for channel in &channels {
            assert_eq!(channel.data, gray.data);
        }
        let image = render_rgb(&scene, &rays, &pose, &settings).expect("rgb");
        let again = render_rgb(&scene, &rays, &pose, &settings).expect("rgb");
        assert_eq!(image, again);
        // Independent noise per channel.
        let differing = image
            .pixels()
            .filter(|pixel| pixel[0] != pixel[1] || pixel[1] != pixel[2])
            .count();
        assert!(differing > 1_000, "{differing}");
    }

    #[test]
    fn edge_pixel_is_the_area_average() {
        // Stripes seen square-on from 1 m with fx = 100: the band boundary
        // at x = 0.0025 m images at u = 19.75, a quarter into pixel 20
        // (which covers [19.5, 20.5]).
        let camera = CameraModel::from_intrinsics(&rig::Intrinsics {
            image_width: 40,
            image_height: 30,
            camera_matrix: Matrix3::new(100.0, 0.0, 19.5, 0.0, 100.0, 14.5, 0.0, 0.0, 1.0),
            distortion: vec![0.0; 5],
            model: rig::DistortionModel::OpenCvPolynomial,
        })
        .expect("camera");
        let rays = RayMap::new(&camera).expect("rays");
        let scene = Scene {
            objects: vec![PlanarObject::new(
                "stripes",
                Pose::identity(),
                Extent::centred(2.0, 2.0),
                Material::Stripes {
                    first: 0.0,
                    second: 1.0,
                    band_m: 0.2025,
                    start_x: -0.2,
                },
            )],
        };
        let pose = Pose::translation(0.0, 0.0, -1.0);
        let settings = RenderSettings {
            gain: 100.0,
            offset: 0.0,
            ..RenderSettings::default()
        };
        let (image, _) = render_linear(&scene, &rays, &pose, &settings).expect("render");
        assert!((image.get(19, 10) - 0.0).abs() < 1e-4);
        assert!(
            (image.get(20, 10) - 75.0).abs() < 1e-3,
            "{}",
            image.get(20, 10)
        );
        assert!((image.get(21, 10) - 100.0).abs() < 1e-4);
        // An edge at an angle: band boundary x = 0.0025 m rotated by 30° about
        // the optical axis; pixel values are exact coverages, so the row sums
        // locate the edge exactly.
        let tilted = Scene {
            objects: vec![PlanarObject {
                table_from_object: Pose::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
                ),
                ..scene.objects[0].clone()
            }],
        };
        let (image, _) = render_linear(&tilted, &rays, &pose, &settings).expect("render");
        for v in 8..22u32 {
            // Boundary: points with x' = x cos θ + y sin θ = 0.0025 in the
            // rotated frame; in pixels u = 19.5 + 100 x, y = (v − 14.5) / 100.
            let y = (f64::from(v) - 14.5) / 100.0;
            let x = (0.0025 - y * 0.5f64.sin()) / 0.5f64.cos();
            let expected_u = 19.5 + 100.0 * x;
            let first = 10u32;
            let sum: f64 = (first..30)
                .map(|u| f64::from(image.get(u, v)) / 100.0)
                .sum();
            // Dark (0) left of the edge, bright (1) right: Σ = 29.5 − e.
            let found = 29.5 - sum;
            assert!(
                (found - expected_u).abs() < 1e-4,
                "row {v}: {found} vs {expected_u}"
            );
        }
    }

    #[test]
    fn blur_preserves_the_mean_and_noise_is_seeded() {
        let image = LinearImage {
            width: 32,
            height: 8,
            data: (0..256)
                .map(|i| if i % 32 < 16 { 20.0 } else { 200.0 })
                .collect(),
        };
        let blurred = gaussian_blur(&image, 1.0);
        // A step blurred by a sampled unit Gaussian: the last dark pixel gets
        // 180 · Σ_{k≥1} w_k = 180 · 0.75333 / 2.50663 of the step.
        assert!((blurred.get(15, 4) - (20.0 + 180.0 * 0.753_33 / 2.506_63)).abs() < 0.01);
        assert!((blurred.get(15, 4) + blurred.get(16, 4) - 220.0).abs() < 1e-3);
        assert!((blurred.get(0, 4) - 20.0).abs() < 1e-3);
        let settings = RenderSettings {
            seed: 7,
            ..RenderSettings::default()
        };
        let a = add_noise_and_quantise(&blurred, &settings);
        let b = add_noise_and_quantise(&blurred, &settings);
        assert_eq!(a, b);
        let c = add_noise_and_quantise(
            &blurred,
            &RenderSettings {
                seed: 8,
                ..settings
            },
        );
        assert_ne!(a, c);
    }
}
