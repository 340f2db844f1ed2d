//! The pinhole camera with OpenCV's distortion model, in OpenCV's conventions:
//! camera frame x right, y down, z forward; pixel (0, 0) is the centre of the
//! first pixel. The forward model is OpenCV's `projectPoints`:
//!
//! ```text
//! r² = x² + y²                      (x, y) = (X/Z, Y/Z)
//! radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//! x'' = x radial + 2 p1 x y + p2 (r² + 2x²) + s1 r² + s2 r⁴
//! y'' = y radial + p1 (r² + 2y²) + 2 p2 x y + s3 r² + s4 r⁴
//! u = fx x'' + cx,  v = fy y'' + cy
//! ```
//!
//! The tilted-sensor terms (τx, τy) are not modelled.

use nalgebra::{Matrix2, Matrix2x3, Point2, Point3, Vector2};

/// Largest normalised radius the model is checked for monotonicity up to
/// (about 84° off axis).
const RADIUS_SCAN_LIMIT: f64 = 10.0;
/// Residual (normalised units) below which the inverse distortion is
/// accepted: 1e-10 is about 1.5e-7 px at fx = 1500.
const UNDISTORT_TOLERANCE: f64 = 1e-10;

/// OpenCV's distortion coefficients, unused ones zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Coefficients {
    /// k1 … k6.
    k: [f64; 6],
    /// p1, p2.
    p: [f64; 2],
    /// s1 … s4 (thin prism).
    s: [f64; 4],
}

/// Pinhole intrinsics and OpenCV distortion coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    coefficients: Coefficients,
    /// Undistorted normalised radius up to which the distortion is a
    /// one-to-one map (`f64::INFINITY` when it never folds).
    max_radius: f64,
}

impl CameraModel {
    /// Builds a model from focal lengths, principal point and OpenCV's
    /// distortion coefficients in OpenCV's order
    /// (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4]]]; missing ones are zero,
    /// extra ones ignored).
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, distortion: &[f64]) -> CameraModel {
        let get = |index: usize| distortion.get(index).copied().unwrap_or(0.0);
        let coefficients = Coefficients {
            k: [get(0), get(1), get(4), get(5), get(6), get(7)],
            p: [get(2), get(3)],
            s: [get(8), get(9), get(10), get(11)],
        };
        let mut model = CameraModel {
            fx,
            fy,
            cx,
            cy,
            coefficients,
            max_radius: f64::INFINITY,
        };
        model.max_radius = model.monotonic_radius();
        model
    }

    /// The twelve distortion coefficients in OpenCV's order.
    pub fn distortion(&self) -> [f64; 12] {
        let Coefficients { k, p, s } = self.coefficients;
        [
            k[0], k[1], p[0], p[1], k[2], k[3], k[4], k[5], s[0], s[1], s[2], s[3],
        ]
    }

    /// True when every distortion coefficient is zero.
    pub fn is_pinhole(&self) -> bool {
        self.coefficients == Coefficients::default()
    }

    /// The undistorted normalised radius up to which projection is defined:
    /// beyond it the distortion polynomial folds back.
    pub fn max_radius(&self) -> f64 {
        self.max_radius
    }

    /// The smallest radius at which the radial map `r ↦ r·radial(r)` stops
    /// increasing (or its denominator vanishes), scanned on a fine grid.
    fn monotonic_radius(&self) -> f64 {
        if self.is_pinhole() {
            return f64::INFINITY;
        }
        let step = 1e-3;
        let mut previous = 0.0;
        let mut r = step;
        while r <= RADIUS_SCAN_LIMIT {
            let (numerator, denominator) = self.radial_parts(r * r);
            if denominator <= 1e-9 {
                return r - step;
            }
            // Tangential and thin-prism terms are small next to the radial
            // term; the radial map alone decides where the model folds.
            let rho = r * numerator / denominator;
            if rho <= previous {
                return r - step;
            }
            previous = rho;
            r += step;
        }
        f64::INFINITY
    }

    fn radial_parts(&self, r2: f64) -> (f64, f64) {
        let k = &self.coefficients.k;
        let numerator = 1.0 + r2 * (k[0] + r2 * (k[1] + r2 * k[2]));
        let denominator = 1.0 + r2 * (k[3] + r2 * (k[4] + r2 * k[5]));
        (numerator, denominator)
    }

    /// Applies the distortion to undistorted normalised coordinates.
    pub fn distort(&self, point: Vector2<f64>) -> Vector2<f64> {
        self.distort_with_jacobian(point).0
    }

    /// The distortion and its 2×2 Jacobian `∂(x'', y'')/∂(x, y)`.
    pub fn distort_with_jacobian(&self, point: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        let (x, y) = (point.x, point.y);
        let Coefficients { k, p, s } = self.coefficients;
        let r2 = x * x + y * y;
        let (numerator, denominator) = self.radial_parts(r2);
        let d_numerator = k[0] + r2 * (2.0 * k[1] + 3.0 * r2 * k[2]);
        let d_denominator = k[3] + r2 * (2.0 * k[4] + 3.0 * r2 * k[5]);
        let radial = numerator / denominator;
        // d radial / d r².
        let d_radial =
            (d_numerator * denominator - numerator * d_denominator) / (denominator * denominator);
        let prism_x = s[0] + 2.0 * s[1] * r2;
        let prism_y = s[2] + 2.0 * s[3] * r2;
        let distorted = Vector2::new(
            x * radial
                + 2.0 * p[0] * x * y
                + p[1] * (r2 + 2.0 * x * x)
                + s[0] * r2
                + s[1] * r2 * r2,
            y * radial
                + p[0] * (r2 + 2.0 * y * y)
                + 2.0 * p[1] * x * y
                + s[2] * r2
                + s[3] * r2 * r2,
        );
        let jacobian = Matrix2::new(
            radial + 2.0 * x * x * d_radial + 2.0 * p[0] * y + 6.0 * p[1] * x + 2.0 * x * prism_x,
            2.0 * x * y * d_radial + 2.0 * p[0] * x + 2.0 * p[1] * y + 2.0 * y * prism_x,
            2.0 * x * y * d_radial + 2.0 * p[0] * x + 2.0 * p[1] * y + 2.0 * x * prism_y,
            radial + 2.0 * y * y * d_radial + 6.0 * p[0] * y + 2.0 * p[1] * x + 2.0 * y * prism_y,
        );
        (distorted, jacobian)
    }

    /// Inverts the distortion by Newton's method: the undistorted normalised
    /// coordinates whose distortion is `distorted`, to a residual below
    /// 1e-10 (normalised), or `None` when there is no such point inside the
    /// one-to-one region of the model.
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        if self.is_pinhole() {
            return Some(distorted);
        }
        let mut point = distorted;
        let mut residual_norm = f64::INFINITY;
        for _ in 0..60 {
            let (value, jacobian) = self.distort_with_jacobian(point);
            let residual = value - distorted;
            residual_norm = residual.norm();
            if residual_norm < 1e-15 {
                break;
            }
            let step = jacobian.try_inverse()? * residual;
            // Damp steps that would leave the one-to-one region.
            let mut next = point - step;
            let mut tries = 0;
            while next.norm() >= self.max_radius && tries < 30 {
                next = point - (point - next) * 0.5;
                tries += 1;
            }
            point = next;
            if step.norm() < 1e-16 {
                let (value, _) = self.distort_with_jacobian(point);
                residual_norm = (value - distorted).norm();
                break;
            }
        }
        (residual_norm < UNDISTORT_TOLERANCE && point.norm() < self.max_radius).then_some(point)
    }

    /// Pixel of undistorted normalised coordinates (no range check).
    pub fn pixel_from_normalised(&self, point: Vector2<f64>) -> Point2<f64> {
        let distorted = self.distort(point);
        Point2::new(
            self.fx * distorted.x + self.cx,
            self.fy * distorted.y + self.cy,
        )
    }

    /// Pixel of a point in the camera frame; `None` behind the camera or
    /// outside the one-to-one region of the distortion.
    pub fn project(&self, point_in_camera: &Point3<f64>) -> Option<Point2<f64>> {
        if point_in_camera.z <= 1e-9 {
            return None;
        }
        let normalised = Vector2::new(
            point_in_camera.x / point_in_camera.z,
            point_in_camera.y / point_in_camera.z,
        );
        if normalised.norm() >= self.max_radius {
            return None;
        }
        Some(self.pixel_from_normalised(normalised))
    }

    /// The pixel and its 2×3 Jacobian with respect to the camera-frame point.
    pub fn project_with_jacobian(
        &self,
        point_in_camera: &Point3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let z = point_in_camera.z;
        if z <= 1e-9 {
            return None;
        }
        let normalised = Vector2::new(point_in_camera.x / z, point_in_camera.y / z);
        if normalised.norm() >= self.max_radius {
            return None;
        }
        let (distorted, distortion_jacobian) = self.distort_with_jacobian(normalised);
        let pixel = Point2::new(
            self.fx * distorted.x + self.cx,
            self.fy * distorted.y + self.cy,
        );
        let focal = Matrix2::new(self.fx, 0.0, 0.0, self.fy);
        let normalised_jacobian = Matrix2x3::new(
            1.0 / z,
            0.0,
            -point_in_camera.x / (z * z),
            0.0,
            1.0 / z,
            -point_in_camera.y / (z * z),
        );
        Some((pixel, focal * distortion_jacobian * normalised_jacobian))
    }

    /// The undistorted normalised coordinates of a pixel, or `None` outside
    /// the region where the distortion can be inverted.
    pub fn normalised_from_pixel(&self, pixel: &Point2<f64>) -> Option<Vector2<f64>> {
        self.undistort(Vector2::new(
            (pixel.x - self.cx) / self.fx,
            (pixel.y - self.cy) / self.fy,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distorted_camera() -> CameraModel {
        CameraModel::new(
            1400.0,
            1395.0,
            960.0,
            540.0,
            &[-0.12, 0.05, 1e-4, -2e-4, 0.01],
        )
    }

    #[test]
    fn undistortion_inverts_distortion_across_the_image() {
        for camera in [
            distorted_camera(),
            CameraModel::new(1400.0, 1400.0, 960.0, 540.0, &[]),
            CameraModel::new(
                1400.0,
                1400.0,
                960.0,
                540.0,
                &[0.1, -0.05, 1e-4, 1e-4, 0.0, 0.05, -0.02, 0.01],
            ),
        ] {
            for u in (0..=1920).step_by(160) {
                for v in (0..=1080).step_by(120) {
                    let pixel = Point2::new(f64::from(u), f64::from(v));
                    let normalised = camera.normalised_from_pixel(&pixel).expect("invertible");
                    let back = camera.pixel_from_normalised(normalised);
                    assert!((back - pixel).norm() < 1e-6, "{pixel} -> {back}");
                }
            }
        }
    }

    #[test]
    fn projection_jacobian_matches_finite_differences() {
        let camera = distorted_camera();
        let point = Point3::new(0.3, -0.2, 1.4);
        let (_, jacobian) = camera.project_with_jacobian(&point).expect("in front");
        for axis in 0..3 {
            let mut plus = point;
            let mut minus = point;
            plus[axis] += 1e-6;
            minus[axis] -= 1e-6;
            let numeric = (camera.project(&plus).expect("front")
                - camera.project(&minus).expect("front"))
                / 2e-6;
            assert!((numeric - jacobian.column(axis)).norm() < 1e-3);
        }
        assert!(camera.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn distortion_round_trips_in_opencv_order() {
        let coefficients = [
            -0.12, 0.05, 1e-4, -2e-4, 0.01, 0.001, 0.002, 0.003, 1e-5, 2e-5, 3e-5, 4e-5,
        ];
        let camera = CameraModel::new(1.0, 1.0, 0.0, 0.0, &coefficients);
        assert_eq!(camera.distortion(), coefficients);
        assert!(!camera.is_pinhole());
    }

    #[test]
    fn a_folding_distortion_is_not_projected_past_its_fold() {
        // Strong barrel distortion folds back at r = 1/sqrt(3 * 0.4) ≈ 0.91.
        let camera = CameraModel::new(500.0, 500.0, 320.0, 240.0, &[-0.4]);
        assert!(camera.max_radius() < 1.0);
        assert!(camera.project(&Point3::new(2.0, 0.0, 1.0)).is_none());
        assert!(camera.project(&Point3::new(0.5, 0.0, 1.0)).is_some());
    }
}
