//! Sub-pixel marker corners from straight-line fits to the four edges of the
//! black border, intersected. Unlike `cornerSubPix` on a convex corner, which
//! blur pulls inwards (markers come out too small, depth too long), an edge's
//! mid-level crossing is unbiased under a symmetric blur. Lines are fitted in
//! undistorted normalised coordinates, where the edges are straight.

use geometry::CameraModel;
use nalgebra::{Matrix2, Point2, Vector2};

use crate::gray_image::GrayImage;

/// Refinement passes; the second re-centres every profile on the first fit.
const PASSES: usize = 2;
/// Profile sample step along the edge normal, px.
const PROFILE_STEP_PX: f64 = 0.5;
/// Edge residuals beyond this many robust sigmas are outliers (occluders,
/// neighbouring edges); never below `MIN_OUTLIER_PX`.
const OUTLIER_SIGMAS: f64 = 3.0;
const MIN_OUTLIER_PX: f64 = 0.25;
/// Smallest local step across an edge, gray levels.
const MIN_EDGE_STEP: f64 = 8.0;
/// Share of an edge's samples that must survive for the fit to count.
const MIN_INLIER_SHARE: f64 = 0.5;

/// How far to look across an edge, and the gray levels on either side.
#[derive(Debug, Clone, Copy)]
pub struct EdgeGeometry {
    /// How far the profile reaches into the marker, px: at most the black
    /// border (one cell), beyond which code bits may be white.
    pub inward_px: f64,
    /// How far it reaches out, px: at most the white quiet zone.
    pub outward_px: f64,
    /// Gray level of the border (inside) and of the surround (outside).
    pub inside_level: f64,
    pub outside_level: f64,
    /// How far a corner may move from its whole-pixel start, px: the
    /// contour polygon of a large marker can be several pixels off.
    pub max_shift_px: f64,
}

impl EdgeGeometry {
    /// Chooses the profile from the marker's size: `cell_px` is the image
    /// size of one code cell, `quiet_zone_cells` the white margin outside the
    /// border in cells; the levels come from reading the code.
    pub fn for_marker(
        cell_px: f64,
        quiet_zone_cells: f64,
        inside_level: f64,
        outside_level: f64,
    ) -> EdgeGeometry {
        EdgeGeometry {
            inward_px: (0.9 * cell_px).clamp(1.5, 8.0),
            outward_px: (0.9 * quiet_zone_cells * cell_px).clamp(1.5, 8.0),
            inside_level,
            outside_level,
            max_shift_px: 2.0 + 0.3 * cell_px,
        }
    }

    /// Half-length of the symmetric window that measures the local levels.
    fn level_half_length_px(&self) -> f64 {
        self.inward_px.min(self.outward_px).min(4.0)
    }
}

/// A straight line in normalised coordinates: points `p` with `normal · p = offset`.
#[derive(Debug, Clone, Copy)]
struct Line {
    normal: Vector2<f64>,
    offset: f64,
}

impl Line {
    fn intersect(&self, other: &Line) -> Option<Vector2<f64>> {
        let system = Matrix2::new(self.normal.x, self.normal.y, other.normal.x, other.normal.y);
        system
            .try_inverse()
            .map(|inverse| inverse * Vector2::new(self.offset, other.offset))
    }
}

/// Refines the four corners (TL, TR, BR, BL, clockwise on screen) of a
/// marker; `None` when an edge cannot be measured (occluded, off-image,
/// blurred away).
pub fn refine_corners(
    image: &GrayImage,
    camera: &CameraModel,
    corners_px: &[Point2<f64>; 4],
    geometry: EdgeGeometry,
) -> Option<[Point2<f64>; 4]> {
    let mut corners_normalised = [Vector2::zeros(); 4];
    for (slot, corner) in corners_normalised.iter_mut().zip(corners_px) {
        *slot = camera.normalised_from_pixel(corner)?;
    }
    for _ in 0..PASSES {
        let mut lines = Vec::with_capacity(4);
        for edge in 0..4 {
            let start = corners_normalised[edge];
            let end = corners_normalised[(edge + 1) % 4];
            lines.push(fit_edge(image, camera, start, end, geometry)?);
        }
        let mut refined = corners_normalised;
        for (corner, slot) in refined.iter_mut().enumerate() {
            *slot = lines[(corner + 3) % 4].intersect(&lines[corner])?;
        }
        corners_normalised = refined;
    }
    let refined = corners_normalised.map(|corner| camera.pixel_from_normalised(corner));
    // A refinement that moved a corner far is following some other edge.
    let limit = geometry.max_shift_px;
    let plausible = refined
        .iter()
        .zip(corners_px)
        .all(|(new, old)| (new - old).norm() <= limit && image.contains(new.x, new.y, 1.0));
    plausible.then_some(refined)
}

fn fit_edge(
    image: &GrayImage,
    camera: &CameraModel,
    start: Vector2<f64>,
    end: Vector2<f64>,
    geometry: EdgeGeometry,
) -> Option<Line> {
    let start_px = camera.pixel_from_normalised(start);
    let end_px = camera.pixel_from_normalised(end);
    let length_px = (end_px - start_px).norm();
    // Stay clear of the corners, where the profile would cross the next edge.
    let clearance_px = geometry.inward_px.max(geometry.outward_px).min(4.0) + 2.0;
    if length_px < 2.0 * clearance_px + 2.0 {
        return None;
    }
    let first = clearance_px / length_px;
    let samples = ((length_px - 2.0 * clearance_px) / 1.0).clamp(3.0, 60.0) as usize;
    let mut points = Vec::with_capacity(samples);
    for index in 0..samples {
        let along = first + (1.0 - 2.0 * first) * (index as f64 + 0.5) / samples as f64;
        let on_edge = start + (end - start) * along;
        let ahead = start + (end - start) * (along + 1e-3);
        let centre_px = camera.pixel_from_normalised(on_edge);
        let tangent = camera.pixel_from_normalised(ahead) - centre_px;
        let Some(tangent) = tangent.try_normalize(1e-12) else {
            continue;
        };
        // Clockwise corners: the marker's inside is to the right of the
        // direction of travel on screen, so (t.y, −t.x) points outwards.
        let outward = Vector2::new(tangent.y, -tangent.x);
        if let Some(offset) = crossing_offset(image, centre_px, outward, &geometry) {
            let edge_px = centre_px + outward * offset;
            if let Some(point) = camera.normalised_from_pixel(&edge_px) {
                points.push(point);
            }
        }
    }
    let pixels_per_unit = camera.fx;
    fit_line_robust(&points, pixels_per_unit, samples)
}

/// Signed distance (px, along `outward`) from `centre` to the edge: the
/// crossing of the mid level between the two sides — first the marker's
/// global levels, then the local levels measured symmetrically about the
/// crossing, so neither illumination nor the PSF's width biases it.
fn crossing_offset(
    image: &GrayImage,
    centre: Point2<f64>,
    outward: Vector2<f64>,
    geometry: &EdgeGeometry,
) -> Option<f64> {
    let first = -(geometry.inward_px / PROFILE_STEP_PX).round() as i32;
    let last = (geometry.outward_px / PROFILE_STEP_PX).round() as i32;
    let mut profile = Vec::with_capacity((last - first + 1) as usize);
    for step in first..=last {
        let t = f64::from(step) * PROFILE_STEP_PX;
        let point = centre + outward * t;
        profile.push((t, image.sample(point.x, point.y)?));
    }
    let rising = geometry.outside_level > geometry.inside_level;
    let mut offset = find_crossing(
        &profile,
        0.5 * (geometry.inside_level + geometry.outside_level),
        0.0,
        rising,
    )?;
    let half = geometry.level_half_length_px();
    for _ in 0..2 {
        let inner_point = centre + outward * (offset - half);
        let outer_point = centre + outward * (offset + half);
        let (Some(inner), Some(outer)) = (
            image.sample(inner_point.x, inner_point.y),
            image.sample(outer_point.x, outer_point.y),
        ) else {
            break;
        };
        // The local step must go the marker's way and be a real edge.
        if (outer > inner) != rising || (outer - inner).abs() < MIN_EDGE_STEP {
            return None;
        }
        offset = find_crossing(&profile, 0.5 * (inner + outer), offset, rising)?;
    }
    Some(offset)
}

/// The crossing of `level` nearest to `near` on a piecewise-linear profile.
fn find_crossing(profile: &[(f64, f64)], level: f64, near: f64, rising: bool) -> Option<f64> {
    let mut best: Option<f64> = None;
    for pair in profile.windows(2) {
        let ((t0, v0), (t1, v1)) = (pair[0], pair[1]);
        let crosses = if rising {
            v0 < level && v1 >= level
        } else {
            v0 > level && v1 <= level
        };
        if !crosses {
            continue;
        }
        let t = t0 + (level - v0) / (v1 - v0) * (t1 - t0);
        if best.is_none_or(|b| (t - near).abs() < (b - near).abs()) {
            best = Some(t);
        }
    }
    best
}

/// Total-least-squares line through the points with one round of outlier
/// rejection; residual thresholds are in px (`pixels_per_unit` converts).
fn fit_line_robust(
    points: &[Vector2<f64>],
    pixels_per_unit: f64,
    attempted: usize,
) -> Option<Line> {
    let minimum = ((attempted as f64 * MIN_INLIER_SHARE).ceil() as usize).max(3);
    if points.len() < minimum {
        return None;
    }
    let line = fit_line(points)?;
    let residuals: Vec<f64> = points
        .iter()
        .map(|p| (line.normal.dot(p) - line.offset).abs() * pixels_per_unit)
        .collect();
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let robust_sigma = 1.4826 * sorted[sorted.len() / 2];
    let limit = (OUTLIER_SIGMAS * robust_sigma).max(MIN_OUTLIER_PX);
    let inliers: Vec<Vector2<f64>> = points
        .iter()
        .zip(&residuals)
        .filter(|(_, residual)| **residual <= limit)
        .map(|(point, _)| *point)
        .collect();
    if inliers.len() < minimum {
        return None;
    }
    fit_line(&inliers)
}

fn fit_line(points: &[Vector2<f64>]) -> Option<Line> {
    let count = points.len() as f64;
    let centroid = points.iter().sum::<Vector2<f64>>() / count;
    let mut scatter = Matrix2::zeros();
    for point in points {
        let d = point - centroid;
        scatter += d * d.transpose();
    }
    let eigen = scatter.symmetric_eigen();
    // The normal is the direction of least spread.
    let index = if eigen.eigenvalues[0] < eigen.eigenvalues[1] {
        0
    } else {
        1
    };
    let normal: Vector2<f64> = eigen.eigenvectors.column(index).into();
    let normal = normal.try_normalize(1e-15)?;
    Some(Line {
        normal,
        offset: normal.dot(&centroid),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blurred dark square on a bright background, rendered by area
    /// sampling: the test knows its exact corners.
    fn render_square(corners: &[Point2<f64>; 4], width: usize, height: usize) -> Vec<u8> {
        let inside = |x: f64, y: f64| {
            (0..4).all(|k| {
                let a = corners[k];
                let b = corners[(k + 1) % 4];
                (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x) >= 0.0
            })
        };
        let samples = 8;
        let mut sharp = vec![0.0f64; width * height];
        for y in 0..height {
            for x in 0..width {
                let mut dark = 0;
                for sy in 0..samples {
                    for sx in 0..samples {
                        let px = x as f64 - 0.5 + (sx as f64 + 0.5) / samples as f64;
                        let py = y as f64 - 0.5 + (sy as f64 + 0.5) / samples as f64;
                        if inside(px, py) {
                            dark += 1;
                        }
                    }
                }
                let share = f64::from(dark) / f64::from((samples * samples) as u32);
                sharp[y * width + x] = 220.0 - 190.0 * share;
            }
        }
        // Separable Gaussian blur, sigma 1 px.
        let kernel: Vec<f64> = (-3..=3)
            .map(|i: i32| (-(f64::from(i * i)) / 2.0).exp())
            .collect();
        let norm: f64 = kernel.iter().sum();
        let blur = |source: &Vec<f64>, horizontal: bool| {
            let mut out = vec![0.0; width * height];
            for y in 0..height {
                for x in 0..width {
                    let mut sum = 0.0;
                    for (k, weight) in kernel.iter().enumerate() {
                        let o = k as i64 - 3;
                        let (sx, sy) = if horizontal {
                            ((x as i64 + o).clamp(0, width as i64 - 1) as usize, y)
                        } else {
                            (x, (y as i64 + o).clamp(0, height as i64 - 1) as usize)
                        };
                        sum += weight * source[sy * width + sx];
                    }
                    out[y * width + x] = sum / norm;
                }
            }
            out
        };
        let blurred = blur(&blur(&sharp, true), false);
        blurred
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect()
    }

    #[test]
    fn recovers_corners_of_a_blurred_tilted_square_to_a_twentieth_of_a_pixel() {
        let truth = [
            Point2::new(30.3, 20.7),
            Point2::new(91.6, 26.2),
            Point2::new(86.1, 84.9),
            Point2::new(25.2, 78.4),
        ];
        let (width, height) = (120, 110);
        let pixels = render_square(&truth, width, height);
        let image = GrayImage::from_slice(&pixels, width, height).expect("sized");
        let camera = CameraModel::new(500.0, 500.0, 60.0, 55.0, &[]);
        let rough = truth.map(|c| Point2::new(c.x.round() + 1.0, c.y.round() - 1.0));
        let refined = refine_corners(
            &image,
            &camera,
            &rough,
            EdgeGeometry::for_marker(10.0, 1.0, 30.0, 220.0),
        )
        .expect("refines");
        for (found, expected) in refined.iter().zip(&truth) {
            assert!(
                (found - expected).norm() < 0.05,
                "corner {found} expected {expected}"
            );
        }
    }
}
