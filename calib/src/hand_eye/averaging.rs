//! Means of rotations and poses, and how far a set of poses spreads about
//! its mean.

use geometry::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// How far a set of estimates of one pose spreads about their mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSpread {
    /// RMS distance of the translations from their mean, metres.
    pub translation_m: f64,
    /// RMS angle of the rotations from their mean, radians.
    pub rotation_rad: f64,
}

impl PoseSpread {
    /// "4.6 mm / 0.09°".
    pub fn describe(&self) -> String {
        format!(
            "{:.1} mm / {:.2}°",
            self.translation_m * 1e3,
            self.rotation_rad.to_degrees()
        )
    }
}

/// The rotation closest to `matrix` in the Frobenius norm (the orthogonal
/// polar factor with the determinant forced to +1), or `None` when the
/// matrix carries no rotation (rank below two).
pub(crate) fn nearest_rotation(matrix: &Matrix3<f64>) -> Option<UnitQuaternion<f64>> {
    let svd = matrix.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut singular = svd.singular_values;
    singular.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    if !singular[1].is_finite() || singular[1] <= 1e-12 * singular[0] {
        return None;
    }
    let sign = (u * v_t).determinant().signum();
    let rotation = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, sign)) * v_t;
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(rotation),
    ))
}

/// The chordal L2 mean of poses: the rotation nearest the sum of the
/// rotation matrices, the mean translation. For rotations within tens of
/// degrees of each other it equals the geodesic mean to well below the noise.
pub(crate) fn mean_pose(poses: &[Pose]) -> Option<Pose> {
    if poses.is_empty() {
        return None;
    }
    let rotation_sum: Matrix3<f64> = poses
        .iter()
        .map(|pose| pose.rotation.to_rotation_matrix().into_inner())
        .sum();
    let translation_mean = poses
        .iter()
        .map(|pose| pose.translation.vector)
        .sum::<Vector3<f64>>()
        / poses.len() as f64;
    let rotation = nearest_rotation(&rotation_sum)?;
    Some(Pose::from_parts(
        Translation3::from(translation_mean),
        rotation,
    ))
}

/// The mean of `poses` and their spread about it.
pub(crate) fn mean_and_spread(poses: &[Pose]) -> Option<(Pose, PoseSpread)> {
    let mean = mean_pose(poses)?;
    let count = poses.len() as f64;
    let translation_sq: f64 = poses
        .iter()
        .map(|pose| (pose.translation.vector - mean.translation.vector).norm_squared())
        .sum();
    let rotation_sq: f64 = poses
        .iter()
        .map(|pose| pose.rotation.angle_to(&mean.rotation).powi(2))
        .sum();
    Some((
        mean,
        PoseSpread {
            translation_m: (translation_sq / count).sqrt(),
            rotation_rad: (rotation_sq / count).sqrt(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_of_symmetric_rotations_is_the_middle_one() {
        let middle = UnitQuaternion::from_euler_angles(0.3, -0.4, 2.9);
        let offset = UnitQuaternion::from_euler_angles(0.05, 0.0, 0.0);
        let poses: Vec<Pose> = [offset * middle, middle, offset.inverse() * middle]
            .into_iter()
            .map(|rotation| Pose::from_parts(Translation3::new(1.0, 2.0, 3.0), rotation))
            .collect();
        let (mean, spread) = mean_and_spread(&poses).expect("mean");
        assert!(mean.rotation.angle_to(&middle) < 1e-9);
        assert!((spread.rotation_rad - 0.05 * (2.0f64 / 3.0).sqrt()).abs() < 1e-9);
        assert!(spread.translation_m < 1e-12);
    }

    #[test]
    fn nearest_rotation_of_a_scaled_rotation_is_the_rotation() {
        let rotation = UnitQuaternion::from_euler_angles(-2.0, 1.0, 0.5);
        let matrix = rotation.to_rotation_matrix().into_inner() * 3.0;
        let nearest = nearest_rotation(&matrix).expect("rotation");
        assert!(nearest.angle_to(&rotation) < 1e-12);
        assert!(nearest_rotation(&Matrix3::zeros()).is_none());
    }
}
