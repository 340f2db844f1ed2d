//! The rendering camera: the shared pinhole + OpenCV distortion model
//! ([`geometry::CameraModel`], whose documentation gives the formulas) with
//! the image it renders and the checks a renderer needs (no skew, no tilted
//! sensor), in OpenCV's pixel convention (integer pixel coordinates at pixel
//! centres).

use nalgebra::{Matrix2, Point2, Point3, Vector2, Vector3};
use rig::Intrinsics;

use crate::DatasetError;

/// A camera that can project points and invert its own projection.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    model: geometry::CameraModel,
    intrinsics: Intrinsics,
}

impl CameraModel {
    /// The model of `intrinsics`.
    ///
    /// Fails for a camera matrix with skew (OpenCV's `projectPoints` ignores
    /// it, so a file with skew is ambiguous) and for a tilted sensor
    /// (non-zero τx, τy).
    pub fn from_intrinsics(intrinsics: &Intrinsics) -> Result<CameraModel, DatasetError> {
        let k = &intrinsics.camera_matrix;
        if k[(0, 1)] != 0.0 || k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 {
            return Err(DatasetError::UnsupportedCamera {
                reason: "the camera matrix has skew or is not upper triangular".into(),
            });
        }
        let (fx, fy, cx, cy) = intrinsics.focal_and_centre();
        if !(fx > 0.0 && fy > 0.0 && fx.is_finite() && fy.is_finite()) {
            return Err(DatasetError::UnsupportedCamera {
                reason: format!("focal lengths must be positive, got fx = {fx}, fy = {fy}"),
            });
        }
        let d = &intrinsics.distortion;
        if d.len() > 12 && d[12..].iter().any(|value| *value != 0.0) {
            return Err(DatasetError::UnsupportedCamera {
                reason: "tilted-sensor distortion (τx, τy) is not supported".into(),
            });
        }
        if d.iter().any(|value| !value.is_finite()) {
            return Err(DatasetError::UnsupportedCamera {
                reason: "a distortion coefficient is not finite".into(),
            });
        }
        Ok(CameraModel {
            width: intrinsics.image_width,
            height: intrinsics.image_height,
            fx,
            fy,
            cx,
            cy,
            model: geometry::CameraModel::new(fx, fy, cx, cy, d),
            intrinsics: intrinsics.clone(),
        })
    }

    /// The intrinsics this model was built from.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The shared projection model.
    pub fn model(&self) -> &geometry::CameraModel {
        &self.model
    }

    /// True when every distortion coefficient is zero.
    pub fn is_pinhole(&self) -> bool {
        self.model.is_pinhole()
    }

    /// The undistorted normalised radius up to which projection is defined.
    pub fn max_radius(&self) -> f64 {
        self.model.max_radius()
    }

    /// Applies the distortion to undistorted normalised coordinates.
    pub fn distort(&self, point: Vector2<f64>) -> Vector2<f64> {
        self.model.distort(point)
    }

    /// The distortion and its 2×2 Jacobian `∂(x'', y'')/∂(x, y)`.
    pub fn distort_with_jacobian(&self, point: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        self.model.distort_with_jacobian(point)
    }

    /// Inverts the distortion (see [`geometry::CameraModel::undistort`]).
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        self.model.undistort(distorted)
    }

    /// Pixel of undistorted normalised coordinates (no range check).
    pub fn pixel_of_normalised(&self, point: Vector2<f64>) -> Point2<f64> {
        self.model.pixel_from_normalised(point)
    }

    /// Projects a point given in the camera frame; `None` behind the camera
    /// or outside the one-to-one region of the distortion.
    pub fn project(&self, point: &Point3<f64>) -> Option<Point2<f64>> {
        self.model.project(point)
    }

    /// Undistorted normalised coordinates of a pixel position.
    pub fn normalised_of_pixel(&self, pixel: Point2<f64>) -> Option<Vector2<f64>> {
        self.model.normalised_from_pixel(&pixel)
    }

    /// The viewing ray of a pixel position as `(x, y, 1)` in the camera frame.
    pub fn unproject(&self, pixel: Point2<f64>) -> Option<Vector3<f64>> {
        self.normalised_of_pixel(pixel)
            .map(|normalised| Vector3::new(normalised.x, normalised.y, 1.0))
    }

    /// True when `pixel` lies inside the image with `margin` pixels to spare
    /// on every side; the image covers `[−0.5, width − 0.5] × [−0.5,
    /// height − 0.5]` (pixel centres at integers).
    pub fn contains(&self, pixel: &Point2<f64>, margin: f64) -> bool {
        pixel.x >= -0.5 + margin
            && pixel.y >= -0.5 + margin
            && pixel.x <= f64::from(self.width) - 0.5 - margin
            && pixel.y <= f64::from(self.height) - 0.5 - margin
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    pub(crate) fn intrinsics(distortion: Vec<f64>) -> Intrinsics {
        Intrinsics {
            image_width: 1920,
            image_height: 1080,
            camera_matrix: Matrix3::new(1400.0, 0.0, 965.3, 0.0, 1402.0, 534.8, 0.0, 0.0, 1.0),
            distortion,
            model: rig::DistortionModel::OpenCvPolynomial,
        }
    }

    fn round_trip_worst(model: &CameraModel) -> f64 {
        let mut worst: f64 = 0.0;
        let mut v = -0.5;
        while v <= 1079.5 {
            let mut u = -0.5;
            while u <= 1919.5 {
                let pixel = Point2::new(u, v);
                let ray = model.unproject(pixel).expect("every pixel has a ray");
                let back = model
                    .project(&Point3::new(ray.x * 2.5, ray.y * 2.5, 2.5))
                    .expect("projects");
                worst = worst.max((back - pixel).norm());
                u += 13.7;
            }
            v += 11.3;
        }
        // The image corners themselves.
        for (u, v) in [
            (-0.5, -0.5),
            (1919.5, -0.5),
            (1919.5, 1079.5),
            (-0.5, 1079.5),
        ] {
            let pixel = Point2::new(u, v);
            let ray = model.unproject(pixel).expect("corner has a ray");
            let back = model.project(&Point3::from(ray)).expect("projects");
            worst = worst.max((back - pixel).norm());
        }
        worst
    }

    #[test]
    fn project_unproject_round_trips_with_distortion() {
        let model = CameraModel::from_intrinsics(&intrinsics(vec![-0.12, 0.05, 1e-4, -2e-4, 0.0]))
            .expect("model");
        assert!(model.max_radius() > 1.0);
        let worst = round_trip_worst(&model);
        assert!(worst < 1e-6, "worst round trip {worst} px");
    }

    #[test]
    fn project_unproject_round_trips_without_distortion() {
        let model = CameraModel::from_intrinsics(&intrinsics(vec![0.0; 5])).expect("model");
        assert!(model.is_pinhole());
        let worst = round_trip_worst(&model);
        assert!(worst < 1e-6, "worst round trip {worst} px");
    }

    #[test]
    fn rational_model_round_trips() {
        let model = CameraModel::from_intrinsics(&intrinsics(vec![
            0.3, -0.1, 2e-4, 1e-4, 0.02, 0.4, -0.05, 0.03,
        ]))
        .expect("model");
        let worst = round_trip_worst(&model);
        assert!(worst < 1e-6, "worst round trip {worst} px");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let model = CameraModel::from_intrinsics(&intrinsics(vec![
            -0.12, 0.05, 1e-4, -2e-4, 0.01, 0.02, 0.001, 0.003, 1e-3, -2e-3, 5e-4, 1e-4,
        ]))
        .expect("model");
        let point = Vector2::new(0.31, -0.22);
        let (_, jacobian) = model.distort_with_jacobian(point);
        let h = 1e-6;
        for axis in 0..2 {
            let mut step = Vector2::zeros();
            step[axis] = h;
            let numeric = (model.distort(point + step) - model.distort(point - step)) / (2.0 * h);
            assert!((numeric - jacobian.column(axis)).norm() < 1e-8);
        }
    }

    #[test]
    fn projection_matches_opencv_project_points() {
        use opencv::core::{Mat, Point3d, Vector};
        use opencv::prelude::*;
        let distortion = vec![-0.12, 0.05, 1e-4, -2e-4, 0.01];
        let model = CameraModel::from_intrinsics(&intrinsics(distortion.clone())).expect("model");
        let points = [
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(0.31, -0.2, 1.2),
            Point3::new(-0.6, 0.35, 1.0),
            Point3::new(0.5, 0.3, 0.9),
            Point3::new(-0.02, 0.61, 1.7),
        ];
        let object: Vector<Point3d> = points.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
        let rvec = Mat::from_slice(&[0.0f64, 0.0, 0.0])
            .expect("mat")
            .try_clone()
            .expect("mat");
        let tvec = rvec.try_clone().expect("mat");
        let k = intrinsics(distortion.clone()).camera_matrix;
        let camera_matrix = Mat::from_slice_2d(&[
            [k[(0, 0)], k[(0, 1)], k[(0, 2)]],
            [k[(1, 0)], k[(1, 1)], k[(1, 2)]],
            [k[(2, 0)], k[(2, 1)], k[(2, 2)]],
        ])
        .expect("mat");
        let dist = Mat::from_slice(&distortion)
            .expect("mat")
            .try_clone()
            .expect("mat");
        let mut image_points: Vector<opencv::core::Point2d> = Vector::new();
        opencv::calib3d::project_points_def(
            &object,
            &rvec,
            &tvec,
            &camera_matrix,
            &dist,
            &mut image_points,
        )
        .expect("projectPoints");
        for (point, expected) in points.iter().zip(image_points.iter()) {
            let ours = model.project(point).expect("in front");
            let error = ((ours.x - expected.x).powi(2) + (ours.y - expected.y).powi(2)).sqrt();
            assert!(
                error < 1e-6,
                "{point:?}: ours {ours:?}, OpenCV {expected:?}"
            );
        }
    }

    #[test]
    fn rejects_skew_and_tilt() {
        let mut skewed = intrinsics(vec![0.0; 5]);
        skewed.camera_matrix[(0, 1)] = 0.5;
        assert!(CameraModel::from_intrinsics(&skewed).is_err());
        let mut tilted = vec![0.0; 14];
        tilted[12] = 0.01;
        assert!(CameraModel::from_intrinsics(&intrinsics(tilted)).is_err());
    }
}
