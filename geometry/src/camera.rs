//! The pinhole camera with OpenCV's distortion model, in OpenCV's conventions:
//! camera frame x right, y down, z forward; pixel (0, 0) is the centre of the
//! first pixel.

use nalgebra::{Matrix2, Matrix2x3, Point2, Point3, Vector2};

/// Iterations of the fixed-point undistortion; converges to 1e-12 for the
/// distortions real lenses have inside the image.
const UNDISTORT_ITERATIONS: usize = 30;

/// Pinhole intrinsics and OpenCV distortion coefficients
/// (k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4; the tilt terms τx τy are not modelled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Zero-padded to 12 coefficients.
    pub distortion: [f64; 12],
}

impl CameraModel {
    /// Builds a model from focal lengths, principal point and up to 12
    /// distortion coefficients (the rest are zero).
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, coefficients: &[f64]) -> CameraModel {
        let mut distortion = [0.0; 12];
        for (slot, value) in distortion.iter_mut().zip(coefficients) {
            *slot = *value;
        }
        CameraModel {
            fx,
            fy,
            cx,
            cy,
            distortion,
        }
    }

    /// Distorts a normalised (undistorted) image point `(x/z, y/z)`.
    pub fn distort_normalised(&self, normalised: Vector2<f64>) -> Vector2<f64> {
        let [k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4] = self.distortion;
        let (x, y) = (normalised.x, normalised.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4,
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4,
        )
    }

    /// Pixel of a normalised (undistorted) image point.
    pub fn pixel_from_normalised(&self, normalised: Vector2<f64>) -> Point2<f64> {
        let distorted = self.distort_normalised(normalised);
        Point2::new(
            self.fx * distorted.x + self.cx,
            self.fy * distorted.y + self.cy,
        )
    }

    /// Pixel of a point in the camera frame, or `None` behind the camera.
    pub fn project(&self, point_in_camera: &Point3<f64>) -> Option<Point2<f64>> {
        if point_in_camera.z <= 1e-9 {
            return None;
        }
        Some(self.pixel_from_normalised(Vector2::new(
            point_in_camera.x / point_in_camera.z,
            point_in_camera.y / point_in_camera.z,
        )))
    }

    /// The pixel and its 2×3 Jacobian with respect to the camera-frame point.
    /// The distortion part is differentiated numerically (it is smooth and
    /// cheap; an analytic form for all 12 coefficients is long and brittle).
    pub fn project_with_jacobian(
        &self,
        point_in_camera: &Point3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>)> {
        let z = point_in_camera.z;
        if z <= 1e-9 {
            return None;
        }
        let normalised = Vector2::new(point_in_camera.x / z, point_in_camera.y / z);
        let pixel = self.pixel_from_normalised(normalised);
        let step = 1e-7;
        let mut distortion_jacobian = Matrix2::zeros();
        for axis in 0..2 {
            let mut plus = normalised;
            let mut minus = normalised;
            plus[axis] += step;
            minus[axis] -= step;
            let column =
                (self.distort_normalised(plus) - self.distort_normalised(minus)) / (2.0 * step);
            distortion_jacobian.set_column(axis, &column);
        }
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

    /// The normalised (undistorted) image point of a pixel, by fixed-point
    /// iteration of the distortion model.
    pub fn normalised_from_pixel(&self, pixel: &Point2<f64>) -> Vector2<f64> {
        let distorted = Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy);
        if self.distortion.iter().all(|c| *c == 0.0) {
            return distorted;
        }
        let mut estimate = distorted;
        for _ in 0..UNDISTORT_ITERATIONS {
            let error = self.distort_normalised(estimate) - distorted;
            estimate -= error;
            if error.norm_squared() < 1e-26 {
                break;
            }
        }
        estimate
    }

    /// True when the model has no distortion at all.
    pub fn is_pinhole(&self) -> bool {
        self.distortion.iter().all(|c| *c == 0.0)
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
        let camera = distorted_camera();
        for u in (0..=1920).step_by(160) {
            for v in (0..=1080).step_by(120) {
                let pixel = Point2::new(f64::from(u), f64::from(v));
                let back = camera.pixel_from_normalised(camera.normalised_from_pixel(&pixel));
                assert!((back - pixel).norm() < 1e-6, "{pixel} -> {back}");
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
}
