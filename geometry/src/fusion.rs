//! Information-weighted fusion of independent estimates of one pose.

use crate::{perturb, pose_error, GeometryError, PoseWithCovariance, Tangent6};
use nalgebra::Matrix6;

/// Gauss–Newton iterations of the fusion; two suffice for estimates that agree
/// to within their uncertainty, the rest guard against larger disagreements.
const FUSION_ITERATIONS: usize = 5;

/// Fuses independent estimates of the same pose by their information
/// (inverse covariance): the maximum-likelihood pose to first order, linearised
/// about the current mean and iterated.
pub fn fuse_information_weighted(
    estimates: &[PoseWithCovariance],
) -> Result<PoseWithCovariance, GeometryError> {
    let Some(first) = estimates.first() else {
        return Err(GeometryError::NothingToFuse);
    };
    if estimates.len() == 1 {
        return Ok(*first);
    }
    let informations = estimates
        .iter()
        .map(|estimate| {
            estimate
                .covariance
                .try_inverse()
                .filter(|information| information.iter().all(|value| value.is_finite()))
                .ok_or(GeometryError::CovarianceNotPositiveDefinite)
        })
        .collect::<Result<Vec<Matrix6<f64>>, _>>()?;
    let total_information: Matrix6<f64> = informations.iter().sum();
    let fused_covariance = total_information
        .try_inverse()
        .ok_or(GeometryError::CovarianceNotPositiveDefinite)?;

    let mut mean = first.pose;
    for _ in 0..FUSION_ITERATIONS {
        let mut weighted_error = Tangent6::zeros();
        for (estimate, information) in estimates.iter().zip(&informations) {
            weighted_error += information * pose_error(&estimate.pose, &mean);
        }
        let step = fused_covariance * weighted_error;
        mean = perturb(&mean, &step);
        if step.norm() < 1e-12 {
            break;
        }
    }
    Ok(PoseWithCovariance::new(
        mean,
        crate::covariance::symmetrised(&fused_covariance),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rotation_error_rad, translation_error_m, Covariance6, Pose};
    use nalgebra::{Translation3, UnitQuaternion};

    fn diagonal(value: f64) -> Covariance6 {
        Covariance6::identity() * value
    }

    #[test]
    fn fusing_two_equal_estimates_halves_the_covariance() {
        let pose = Pose::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        let estimate = PoseWithCovariance::new(pose, diagonal(4e-6));
        let fused = fuse_information_weighted(&[estimate, estimate]).expect("fusable");
        assert!((fused.covariance - diagonal(2e-6)).norm() < 1e-15);
        assert!(translation_error_m(&pose, &fused.pose) < 1e-12);
    }

    #[test]
    fn fusion_leans_towards_the_more_certain_estimate() {
        let certain = PoseWithCovariance::new(Pose::identity(), diagonal(1e-6));
        let shifted = Pose::from_parts(
            Translation3::new(0.01, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.01),
        );
        let uncertain = PoseWithCovariance::new(shifted, diagonal(9e-6));
        let fused = fuse_information_weighted(&[certain, uncertain]).expect("fusable");
        assert!((fused.pose.translation.vector.x - 0.001).abs() < 1e-6);
        assert!((rotation_error_rad(&Pose::identity(), &fused.pose) - 0.001).abs() < 1e-6);
    }

    #[test]
    fn fusing_nothing_is_an_error() {
        assert_eq!(
            fuse_information_weighted(&[]),
            Err(GeometryError::NothingToFuse)
        );
    }
}
