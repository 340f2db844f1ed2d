//! Chessboard (X-) corners as saddle points of the image intensity: a
//! weighted quadratic fit in a small window, re-centred until it stops
//! moving. An X-corner is point-symmetric (also under any affine view), so a
//! window centred on it fits no linear term and the saddle sits exactly on the
//! corner — no half-pixel shift, no dead centre pixel, and a window small
//! enough to stay inside the white gap between a ChArUco square's corner and
//! its marker.

use nalgebra::{Matrix2, Point2, SMatrix, SVector, Vector2};

use crate::gray_image::GrayImage;

const MAX_ITERATIONS: usize = 8;
/// Converged when a step is below this, px.
const CONVERGED_PX: f64 = 0.005;

/// Reach of the search window, in squares: the white gap and the markers'
/// borders, short of their code cells.
const SEARCH_REACH_SQUARES: f64 = 0.16;

/// The fit window.
#[derive(Debug, Clone, Copy)]
pub struct SaddleWindow {
    /// Half-size of the square sample grid, px (grid step 1 px).
    pub half_size_px: f64,
}

impl SaddleWindow {
    /// The final window for a ChArUco corner whose white gap to the
    /// neighbouring markers is `gap_px` wide in the image: inside the gap,
    /// where the pattern is exactly an X.
    pub fn for_gap(gap_px: f64) -> SaddleWindow {
        SaddleWindow {
            half_size_px: (0.9 * gap_px).clamp(1.5, 5.0),
        }
    }

    /// A wider window to find the corner from a rough prediction on small
    /// squares (`square_px` wide): it may reach past the gap into the
    /// markers' black borders, which are only roughly symmetric about the
    /// corner, so the result is refined again with [`SaddleWindow::for_gap`].
    pub fn for_search(gap_px: f64, square_px: f64) -> SaddleWindow {
        SaddleWindow {
            half_size_px: (0.9 * gap_px)
                .max(SEARCH_REACH_SQUARES * square_px)
                .clamp(1.5, 5.0),
        }
    }
}

/// Refines an X-corner from `start`; `None` when the intensity there is not a
/// saddle (occluded, blurred away) or the fit wanders off.
pub fn refine_saddle(
    image: &GrayImage,
    start: Point2<f64>,
    window: SaddleWindow,
) -> Option<Point2<f64>> {
    let half = window.half_size_px;
    let reach = half.ceil() as i32;
    let weight_sigma = (half * 0.7).max(0.8);
    let mut centre = start;
    for _ in 0..MAX_ITERATIONS {
        // f(x, y) = a x² + b x y + c y² + d x + e y + f, weighted least squares.
        let mut normal = SMatrix::<f64, 6, 6>::zeros();
        let mut right = SVector::<f64, 6>::zeros();
        let mut min_value = f64::MAX;
        let mut max_value = f64::MIN;
        for j in -reach..=reach {
            for i in -reach..=reach {
                let (x, y) = (f64::from(i), f64::from(j));
                if x.abs() > half + 1e-9 || y.abs() > half + 1e-9 {
                    continue;
                }
                let value = image.sample(centre.x + x, centre.y + y)?;
                min_value = min_value.min(value);
                max_value = max_value.max(value);
                let weight = (-(x * x + y * y) / (2.0 * weight_sigma * weight_sigma)).exp();
                let basis = SVector::<f64, 6>::from([x * x, x * y, y * y, x, y, 1.0]);
                normal += weight * basis * basis.transpose();
                right += weight * value * basis;
            }
        }
        if max_value - min_value < 15.0 {
            return None;
        }
        let coefficients = normal.cholesky()?.solve(&right);
        let (a, b, c, d, e) = (
            coefficients[0],
            coefficients[1],
            coefficients[2],
            coefficients[3],
            coefficients[4],
        );
        let hessian = Matrix2::new(2.0 * a, b, b, 2.0 * c);
        // A saddle has a Hessian with eigenvalues of opposite sign.
        if hessian.determinant() >= 0.0 {
            return None;
        }
        let step = hessian.try_inverse()? * -Vector2::new(d, e);
        if step.norm() > half {
            return None;
        }
        centre += step;
        if (centre - start).norm() > 1.5 * half + 1.0 {
            return None;
        }
        if step.norm() < CONVERGED_PX {
            return Some(centre);
        }
    }
    Some(centre)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An affinely distorted, blurred X-corner at a known sub-pixel position.
    fn render_x_corner(centre: Point2<f64>, size: usize) -> Vec<u8> {
        let axis_a = Vector2::new(1.0, 0.25);
        let axis_b = Vector2::new(-0.35, 1.0);
        let samples = 8;
        let mut sharp = vec![0.0; size * size];
        for y in 0..size {
            for x in 0..size {
                let mut bright = 0;
                for sy in 0..samples {
                    for sx in 0..samples {
                        let p = Vector2::new(
                            x as f64 - 0.5 + (sx as f64 + 0.5) / samples as f64,
                            y as f64 - 0.5 + (sy as f64 + 0.5) / samples as f64,
                        ) - centre.coords;
                        let side_a = axis_a.perp(&p) > 0.0;
                        let side_b = axis_b.perp(&p) > 0.0;
                        if side_a == side_b {
                            bright += 1;
                        }
                    }
                }
                sharp[y * size + x] = 30.0 + 190.0 * f64::from(bright) / 64.0;
            }
        }
        let kernel: Vec<f64> = (-3..=3)
            .map(|i: i32| (-(f64::from(i * i)) / 1.5).exp())
            .collect();
        let norm: f64 = kernel.iter().sum::<f64>().powi(2);
        let mut out = vec![0u8; size * size];
        for y in 3..size - 3 {
            for x in 3..size - 3 {
                let mut sum = 0.0;
                for (ky, wy) in kernel.iter().enumerate() {
                    for (kx, wx) in kernel.iter().enumerate() {
                        sum += wx * wy * sharp[(y + ky - 3) * size + (x + kx - 3)];
                    }
                }
                out[y * size + x] = (sum / norm).round() as u8;
            }
        }
        out
    }

    #[test]
    fn finds_blurred_affine_x_corner_to_a_fiftieth_of_a_pixel() {
        let size = 40;
        for truth in [
            Point2::new(20.3, 19.8),
            Point2::new(19.5, 20.5),
            Point2::new(20.0, 20.0),
        ] {
            let pixels = render_x_corner(truth, size);
            let image = GrayImage::from_slice(&pixels, size, size).expect("sized");
            let start = Point2::new(truth.x.round() + 1.0, truth.y.round());
            let found = refine_saddle(&image, start, SaddleWindow::for_gap(3.0)).expect("saddle");
            assert!(
                (found - truth).norm() < 0.02,
                "found {found}, truth {truth}"
            );
        }
    }

    #[test]
    fn a_flat_patch_is_not_a_saddle() {
        let pixels = vec![128u8; 400];
        let image = GrayImage::from_slice(&pixels, 20, 20).expect("sized");
        assert!(
            refine_saddle(&image, Point2::new(10.0, 10.0), SaddleWindow::for_gap(3.0)).is_none()
        );
    }
}
