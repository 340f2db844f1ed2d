//! Derivatives on SO(3) and SE(3) in the crate's perturbation convention
//! (`t ← t + δt`, `R ← exp(δθ) R`), for solvers that linearise chains of poses.
//!
//! `PoseWithCovariance::compose` and `::inverse` propagate covariances with
//! the same first-order maps; here they are exposed as matrices so that a
//! least-squares solver can build Jacobians from them.

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::{skew, Pose};

/// Below this rotation angle (rad) the series expansions are used: the
/// closed forms divide by θ² and θ³ and lose all precision near zero.
const SMALL_ANGLE_RAD: f64 = 1e-5;

/// The left Jacobian of SO(3): `exp(φ + δ) ≈ exp(J_l(φ) δ) exp(φ)`.
pub fn so3_left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let angle = phi.norm();
    let cross = skew(phi);
    if angle < SMALL_ANGLE_RAD {
        return Matrix3::identity() + cross * 0.5 + cross * cross / 6.0;
    }
    let angle2 = angle * angle;
    Matrix3::identity()
        + cross * ((1.0 - angle.cos()) / angle2)
        + cross * cross * ((angle - angle.sin()) / (angle2 * angle))
}

/// The inverse of [`so3_left_jacobian`]: `log(exp(δ) exp(φ)) ≈ φ + J_l⁻¹(φ) δ`.
/// The right-hand version is `J_r⁻¹(φ) = J_l⁻¹(−φ)`:
/// `log(exp(φ) exp(δ)) ≈ φ + J_l⁻¹(−φ) δ`.
pub fn so3_left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let angle = phi.norm();
    let cross = skew(phi);
    let coefficient = if angle < SMALL_ANGLE_RAD {
        1.0 / 12.0 + angle * angle / 720.0
    } else {
        1.0 / (angle * angle) - (1.0 + angle.cos()) / (2.0 * angle * angle.sin())
    };
    Matrix3::identity() - cross * 0.5 + cross * cross * coefficient
}

/// The first-order maps of `parent_from_child = parent_from_mid · mid_from_child`:
/// the perturbation of the product is `J_a δ_a + J_b δ_b`, returned as
/// `(J_a, J_b)`.
pub fn compose_jacobians(
    parent_from_mid: &Pose,
    mid_from_child: &Pose,
) -> (Matrix6<f64>, Matrix6<f64>) {
    let rotation_a = parent_from_mid.rotation.to_rotation_matrix().into_inner();
    let rotated_b_translation = rotation_a * mid_from_child.translation.vector;
    let mut jacobian_a = Matrix6::identity();
    jacobian_a
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&rotated_b_translation)));
    let mut jacobian_b = Matrix6::zeros();
    jacobian_b
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&rotation_a);
    jacobian_b
        .fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&rotation_a);
    (jacobian_a, jacobian_b)
}

/// The first-order map of inversion: the perturbation of `child_from_parent`
/// is `J δ` for a perturbation `δ` of `parent_from_child`.
pub fn inverse_jacobian(parent_from_child: &Pose) -> Matrix6<f64> {
    let rotation_transposed = parent_from_child
        .rotation
        .to_rotation_matrix()
        .into_inner()
        .transpose();
    let translation = parent_from_child.translation.vector;
    let mut jacobian = Matrix6::zeros();
    jacobian
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-rotation_transposed));
    jacobian
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-rotation_transposed * skew(&translation)));
    jacobian
        .fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(-rotation_transposed));
    jacobian
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{perturb, pose_error, Tangent6};
    use nalgebra::{Translation3, UnitQuaternion};

    const STEP: f64 = 1e-6;

    fn pose_a() -> Pose {
        Pose::from_parts(
            Translation3::new(0.3, -0.2, 1.4),
            UnitQuaternion::from_euler_angles(0.4, -1.1, 2.0),
        )
    }

    fn pose_b() -> Pose {
        Pose::from_parts(
            Translation3::new(-0.5, 0.7, 0.1),
            UnitQuaternion::from_euler_angles(-2.2, 0.3, 0.9),
        )
    }

    /// Central differences of `f` at the identity perturbation, column by column.
    fn numeric_jacobian(f: impl Fn(&Tangent6) -> Tangent6) -> Matrix6<f64> {
        Matrix6::from_fn(|row, column| {
            let mut delta = Tangent6::zeros();
            delta[column] = STEP;
            (f(&delta)[row] - f(&(-delta))[row]) / (2.0 * STEP)
        })
    }

    #[test]
    fn left_jacobian_matches_finite_differences_and_inverts() {
        for phi in [
            Vector3::new(0.3, -1.2, 0.8),
            Vector3::new(1e-7, 0.0, -2e-7),
            Vector3::new(0.0, 3.0, 0.0),
        ] {
            let jacobian = so3_left_jacobian(&phi);
            let base = UnitQuaternion::from_scaled_axis(phi);
            for axis in 0..3 {
                let mut delta = Vector3::zeros();
                delta[axis] = STEP;
                // exp(φ + δ) exp(φ)⁻¹ ≈ exp(J_l δ).
                let plus =
                    (UnitQuaternion::from_scaled_axis(phi + delta) * base.inverse()).scaled_axis();
                let minus =
                    (UnitQuaternion::from_scaled_axis(phi - delta) * base.inverse()).scaled_axis();
                let numeric = (plus - minus) / (2.0 * STEP);
                assert!((numeric - jacobian.column(axis)).norm() < 1e-7, "φ = {phi}");
            }
            let product = so3_left_jacobian_inverse(&phi) * jacobian;
            assert!((product - Matrix3::identity()).norm() < 1e-9, "φ = {phi}");
        }
    }

    #[test]
    fn compose_and_inverse_jacobians_match_finite_differences() {
        let (a, b) = (pose_a(), pose_b());
        let (jacobian_a, jacobian_b) = compose_jacobians(&a, &b);
        let numeric_a = numeric_jacobian(|d| pose_error(&(perturb(&a, d) * b), &(a * b)));
        let numeric_b = numeric_jacobian(|d| pose_error(&(a * perturb(&b, d)), &(a * b)));
        assert!((numeric_a - jacobian_a).norm() < 1e-6);
        assert!((numeric_b - jacobian_b).norm() < 1e-6);
        let numeric_inverse =
            numeric_jacobian(|d| pose_error(&perturb(&a, d).inverse(), &a.inverse()));
        assert!((numeric_inverse - inverse_jacobian(&a)).norm() < 1e-6);
    }
}
