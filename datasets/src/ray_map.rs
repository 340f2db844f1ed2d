//! The per-pixel ray map of a camera: the undistorted normalised ray through
//! every pixel centre, computed once per camera.
//!
//! A sub-pixel position `(u + du, v + dv)` maps to the ray
//! `ray(u, v) + J(u, v)·(du, dv)`, with `J` the 2×2 Jacobian of the inverse
//! distortion taken from the neighbouring pixel centres (central differences;
//! one-sided at the image border). Over half a pixel the error of that
//! linearisation is of the order of 1e-4 px even for strong distortion.

use nalgebra::{Matrix2, Point2, Vector2};
use rayon::prelude::*;

use crate::{CameraModel, DatasetError};

/// Side of the square pixel tiles the renderer bins objects into.
pub const TILE_SIZE: u32 = 16;

/// Undistorted normalised rays at every pixel centre of a camera.
#[derive(Debug, Clone)]
pub struct RayMap {
    width: u32,
    height: u32,
    /// Row-major `(x, y)`, the ray being `(x, y, 1)`.
    rays: Vec<[f64; 2]>,
    /// Per tile, the bounding box `[min_x, min_y, max_x, max_y]` of the
    /// normalised footprints of its pixels.
    tile_bounds: Vec<[f64; 4]>,
    tiles_x: u32,
    tiles_y: u32,
}

impl RayMap {
    /// Inverts the distortion at every pixel centre of `camera`.
    ///
    /// Fails when some pixel has no ray (a distortion that folds over inside
    /// the image).
    pub fn new(camera: &CameraModel) -> Result<RayMap, DatasetError> {
        let (width, height) = (camera.width, camera.height);
        if width < 2 || height < 2 {
            return Err(DatasetError::UnsupportedCamera {
                reason: format!("image of {width}×{height} pixels is too small"),
            });
        }
        // Per row, its rays or the first pixel without one.
        type Row = Result<Vec<[f64; 2]>, (u32, u32)>;
        let rows: Vec<Row> = (0..height)
            .into_par_iter()
            .map(|v| {
                (0..width)
                    .map(|u| {
                        camera
                            .normalised_of_pixel(Point2::new(f64::from(u), f64::from(v)))
                            .map(|ray| [ray.x, ray.y])
                            .ok_or((u, v))
                    })
                    .collect()
            })
            .collect();
        let mut rays = Vec::with_capacity(width as usize * height as usize);
        for row in rows {
            match row {
                Ok(row) => rays.extend(row),
                Err((u, v)) => {
                    return Err(DatasetError::UnsupportedCamera {
                        reason: format!(
                            "the distortion cannot be inverted at pixel ({u}, {v}): it folds over inside the image"
                        ),
                    })
                }
            }
        }
        let tiles_x = width.div_ceil(TILE_SIZE);
        let tiles_y = height.div_ceil(TILE_SIZE);
        let mut map = RayMap {
            width,
            height,
            rays,
            tile_bounds: Vec::new(),
            tiles_x,
            tiles_y,
        };
        map.tile_bounds = (0..tiles_x * tiles_y)
            .into_par_iter()
            .map(|tile| map.compute_tile_bounds(tile % tiles_x, tile / tiles_x))
            .collect();
        Ok(map)
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The normalised ray `(x, y)` through the centre of pixel `(u, v)`.
    #[inline]
    pub fn ray(&self, u: u32, v: u32) -> Vector2<f64> {
        let [x, y] = self.rays[(v * self.width + u) as usize];
        Vector2::new(x, y)
    }

    /// `∂(x, y)/∂(u, v)` at pixel `(u, v)` from the neighbouring centres.
    #[inline]
    pub fn jacobian(&self, u: u32, v: u32) -> Matrix2<f64> {
        let (u0, u1) = (u.saturating_sub(1), (u + 1).min(self.width - 1));
        let (v0, v1) = (v.saturating_sub(1), (v + 1).min(self.height - 1));
        let d_du = (self.ray(u1, v) - self.ray(u0, v)) / f64::from(u1 - u0);
        let d_dv = (self.ray(u, v1) - self.ray(u, v0)) / f64::from(v1 - v0);
        Matrix2::new(d_du.x, d_dv.x, d_du.y, d_dv.y)
    }

    /// The normalised ray of a sub-pixel position `(u + du, v + dv)`,
    /// `|du|, |dv| ≤ 0.5`, by the local linearisation.
    #[inline]
    pub fn ray_at_offset(&self, u: u32, v: u32, du: f64, dv: f64) -> Vector2<f64> {
        self.ray(u, v) + self.jacobian(u, v) * Vector2::new(du, dv)
    }

    /// Tiles along x and y.
    pub fn tiles(&self) -> (u32, u32) {
        (self.tiles_x, self.tiles_y)
    }

    /// The normalised bounding box `[min_x, min_y, max_x, max_y]` of every
    /// sample position of the pixels of tile `(tx, ty)`.
    pub fn tile_bounds(&self, tx: u32, ty: u32) -> [f64; 4] {
        self.tile_bounds[(ty * self.tiles_x + tx) as usize]
    }

    fn compute_tile_bounds(&self, tx: u32, ty: u32) -> [f64; 4] {
        let mut bounds = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        let u_end = ((tx + 1) * TILE_SIZE).min(self.width);
        let v_end = ((ty + 1) * TILE_SIZE).min(self.height);
        for v in ty * TILE_SIZE..v_end {
            for u in tx * TILE_SIZE..u_end {
                let centre = self.ray(u, v);
                let jacobian = self.jacobian(u, v);
                // Half-extent of the pixel's footprint parallelogram.
                let half_x = 0.5 * (jacobian[(0, 0)].abs() + jacobian[(0, 1)].abs());
                let half_y = 0.5 * (jacobian[(1, 0)].abs() + jacobian[(1, 1)].abs());
                bounds[0] = bounds[0].min(centre.x - half_x);
                bounds[1] = bounds[1].min(centre.y - half_y);
                bounds[2] = bounds[2].max(centre.x + half_x);
                bounds[3] = bounds[3].max(centre.y + half_y);
            }
        }
        // A hair of slack against rounding.
        let slack = 1e-9;
        [
            bounds[0] - slack,
            bounds[1] - slack,
            bounds[2] + slack,
            bounds[3] + slack,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Point3};

    fn camera(distortion: Vec<f64>) -> CameraModel {
        CameraModel::from_intrinsics(&rig::Intrinsics {
            image_width: 320,
            image_height: 200,
            camera_matrix: Matrix3::new(300.0, 0.0, 161.0, 0.0, 301.0, 98.5, 0.0, 0.0, 1.0),
            distortion,
            model: rig::DistortionModel::OpenCvPolynomial,
        })
        .expect("camera")
    }

    #[test]
    fn map_rays_project_back_to_pixel_centres_and_offsets() {
        let camera = camera(vec![-0.12, 0.05, 1e-4, -2e-4, 0.0]);
        let map = RayMap::new(&camera).expect("map");
        let mut worst_centre: f64 = 0.0;
        let mut worst_offset: f64 = 0.0;
        for v in (0..200).step_by(7) {
            for u in (0..320).step_by(9) {
                let ray = map.ray(u, v);
                let pixel = camera
                    .project(&Point3::new(ray.x, ray.y, 1.0))
                    .expect("projects");
                worst_centre =
                    worst_centre.max((pixel - Point2::new(f64::from(u), f64::from(v))).norm());
                let ray = map.ray_at_offset(u, v, 0.37, -0.5);
                let pixel = camera
                    .project(&Point3::new(ray.x, ray.y, 1.0))
                    .expect("projects");
                worst_offset = worst_offset
                    .max((pixel - Point2::new(f64::from(u) + 0.37, f64::from(v) - 0.5)).norm());
            }
        }
        assert!(worst_centre < 1e-6, "centre error {worst_centre} px");
        assert!(worst_offset < 2e-3, "offset error {worst_offset} px");
    }

    #[test]
    fn tile_bounds_contain_every_pixel_footprint() {
        let camera = camera(vec![-0.12, 0.05, 1e-4, -2e-4, 0.0]);
        let map = RayMap::new(&camera).expect("map");
        let (tiles_x, tiles_y) = map.tiles();
        assert_eq!((tiles_x, tiles_y), (20, 13));
        for (u, v) in [(0, 0), (319, 199), (17, 33), (160, 100)] {
            let bounds = map.tile_bounds(u / TILE_SIZE, v / TILE_SIZE);
            for (du, dv) in [(-0.5, -0.5), (0.5, 0.5), (0.5, -0.5), (-0.5, 0.5)] {
                let ray = map.ray_at_offset(u, v, du, dv);
                assert!(ray.x >= bounds[0] && ray.x <= bounds[2]);
                assert!(ray.y >= bounds[1] && ray.y <= bounds[3]);
            }
        }
    }
}
