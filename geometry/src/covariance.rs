//! First-order propagation of pose covariance through composition and inversion.

use nalgebra::Matrix3;

use crate::lie::{compose_jacobians, inverse_jacobian};
use crate::{pose_error, Covariance6, GeometryError, Pose};

/// A pose `parent_from_child` and the covariance of its error in the crate's
/// convention (see the crate documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseWithCovariance {
    /// The estimate, `parent_from_child`.
    pub pose: Pose,
    /// Covariance of `(δt, δθ)`, m² and rad².
    pub covariance: Covariance6,
}

impl PoseWithCovariance {
    /// Wraps a pose and its covariance.
    pub fn new(pose: Pose, covariance: Covariance6) -> Self {
        Self { pose, covariance }
    }

    /// A pose known exactly (zero covariance), such as a rig constant.
    pub fn exact(pose: Pose) -> Self {
        Self::new(pose, Covariance6::zeros())
    }

    /// `parent_from_child = self · mid_from_child`, with `self = parent_from_mid`.
    ///
    /// The two estimates are taken as independent. With `δ_a` the error of
    /// `self` and `δ_b` that of `mid_from_child`, to first order
    /// `δθ = α + R_a β` and `δt = a + R_a b − [R_a t_b]× α`.
    pub fn compose(&self, mid_from_child: &PoseWithCovariance) -> PoseWithCovariance {
        let (jacobian_a, jacobian_b) = compose_jacobians(&self.pose, &mid_from_child.pose);
        let covariance = jacobian_a * self.covariance * jacobian_a.transpose()
            + jacobian_b * mid_from_child.covariance * jacobian_b.transpose();
        PoseWithCovariance::new(self.pose * mid_from_child.pose, symmetrised(&covariance))
    }

    /// `child_from_parent`, with its covariance.
    ///
    /// To first order `δθ' = −Rᵀ α` and `δt' = −Rᵀ a − Rᵀ [t]× α`.
    pub fn inverse(&self) -> PoseWithCovariance {
        let jacobian = inverse_jacobian(&self.pose);
        let covariance = jacobian * self.covariance * jacobian.transpose();
        PoseWithCovariance::new(self.pose.inverse(), symmetrised(&covariance))
    }

    /// Standard deviations of translation (m) and rotation (rad), as the
    /// square roots of the traces of the two diagonal blocks.
    pub fn sigmas(&self) -> (f64, f64) {
        let translation: Matrix3<f64> = self.covariance.fixed_view::<3, 3>(0, 0).into();
        let rotation: Matrix3<f64> = self.covariance.fixed_view::<3, 3>(3, 3).into();
        (
            translation.trace().max(0.0).sqrt(),
            rotation.trace().max(0.0).sqrt(),
        )
    }
}

/// Normalised estimation error squared, `δᵀ Σ⁻¹ δ`, of `estimate` against `truth`.
pub fn nees(truth: &Pose, estimate: &PoseWithCovariance) -> Result<f64, GeometryError> {
    let error = pose_error(truth, &estimate.pose);
    let cholesky = estimate
        .covariance
        .cholesky()
        .ok_or(GeometryError::CovarianceNotPositiveDefinite)?;
    let whitened = cholesky.solve(&error);
    Ok(error.dot(&whitened))
}

pub(crate) fn symmetrised(covariance: &Covariance6) -> Covariance6 {
    (covariance + covariance.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{perturb, Tangent6};
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    fn covariance_from_diagonal(sigmas: [f64; 6]) -> Covariance6 {
        let mut covariance = Covariance6::zeros();
        for (index, sigma) in sigmas.iter().enumerate() {
            covariance[(index, index)] = sigma * sigma;
        }
        covariance
    }

    fn sample(rng: &mut ChaCha8Rng, estimate: &PoseWithCovariance) -> Pose {
        let cholesky = estimate.covariance.cholesky().expect("positive definite");
        let white = Tangent6::from_fn(|_, _| StandardNormal.sample(rng));
        perturb(&estimate.pose, &(cholesky.l() * white))
    }

    fn monte_carlo_covariance(samples: &[Pose], mean: &Pose) -> Covariance6 {
        let mut covariance = Covariance6::zeros();
        for sample in samples {
            let error = pose_error(sample, mean);
            covariance += error * error.transpose();
        }
        covariance / samples.len() as f64
    }

    fn assert_covariances_close(predicted: &Covariance6, sampled: &Covariance6) {
        for row in 0..6 {
            for col in 0..6 {
                let scale = (predicted[(row, row)] * predicted[(col, col)]).sqrt();
                let difference = (predicted[(row, col)] - sampled[(row, col)]).abs();
                assert!(
                    difference < 0.05 * scale,
                    "entry ({row},{col}): predicted {} sampled {}",
                    predicted[(row, col)],
                    sampled[(row, col)]
                );
            }
        }
    }

    fn table_from_camera() -> PoseWithCovariance {
        PoseWithCovariance::new(
            Pose::from_parts(
                Translation3::new(0.2, -0.5, 1.2),
                UnitQuaternion::from_euler_angles(2.5, 0.3, -0.7),
            ),
            covariance_from_diagonal([1e-3, 2e-3, 0.5e-3, 2e-3, 1e-3, 3e-3]),
        )
    }

    fn camera_from_target() -> PoseWithCovariance {
        PoseWithCovariance::new(
            Pose::from_parts(
                Translation3::new(-0.3, 0.1, 1.6),
                UnitQuaternion::from_euler_angles(-0.2, 0.9, 1.4),
            ),
            covariance_from_diagonal([0.5e-3, 0.5e-3, 3e-3, 1e-3, 1e-3, 0.5e-3]),
        )
    }

    #[test]
    fn composed_covariance_matches_monte_carlo() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let parent = table_from_camera();
        let child = camera_from_target();
        let predicted = parent.compose(&child);
        let samples: Vec<Pose> = (0..40_000)
            .map(|_| sample(&mut rng, &parent) * sample(&mut rng, &child))
            .collect();
        assert_covariances_close(
            &predicted.covariance,
            &monte_carlo_covariance(&samples, &predicted.pose),
        );
    }

    #[test]
    fn inverted_covariance_matches_monte_carlo() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let estimate = camera_from_target();
        let predicted = estimate.inverse();
        let samples: Vec<Pose> = (0..40_000)
            .map(|_| sample(&mut rng, &estimate).inverse())
            .collect();
        assert_covariances_close(
            &predicted.covariance,
            &monte_carlo_covariance(&samples, &predicted.pose),
        );
    }

    #[test]
    fn nees_of_sampled_errors_averages_six() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let estimate = table_from_camera().compose(&camera_from_target());
        let count = 20_000;
        let mean_nees: f64 = (0..count)
            .map(|_| {
                let truth = sample(&mut rng, &estimate);
                nees(&truth, &estimate).expect("positive definite")
            })
            .sum::<f64>()
            / count as f64;
        assert!((mean_nees - 6.0).abs() < 0.15, "mean NEES {mean_nees}");
    }

    #[test]
    fn nees_refuses_a_singular_covariance() {
        let estimate = PoseWithCovariance::exact(Pose::identity());
        assert_eq!(
            nees(&Pose::identity(), &estimate),
            Err(GeometryError::CovarianceNotPositiveDefinite)
        );
    }
}
