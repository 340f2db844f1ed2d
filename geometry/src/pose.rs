//! Pose algebra in the contract's perturbation convention.

use nalgebra::{
    Matrix3, Matrix3x6, Point3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3,
};

use crate::{Pose, Tangent6};

/// The cross-product matrix: `skew(a) * b == a × b`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Applies a perturbation `(δt, δθ)`: `t + δt`, `exp(δθ) R`.
pub fn perturb(pose: &Pose, delta: &Tangent6) -> Pose {
    let delta_translation = Vector3::new(delta[0], delta[1], delta[2]);
    let delta_rotation =
        UnitQuaternion::from_scaled_axis(Vector3::new(delta[3], delta[4], delta[5]));
    Pose::from_parts(
        Translation3::from(pose.translation.vector + delta_translation),
        delta_rotation * pose.rotation,
    )
}

/// The error of `estimate` against `truth`: `δt = t* − t`, `δθ = log(R* Rᵀ)`,
/// so that `perturb(estimate, pose_error(truth, estimate)) == truth`.
pub fn pose_error(truth: &Pose, estimate: &Pose) -> Tangent6 {
    let delta_translation = truth.translation.vector - estimate.translation.vector;
    let delta_rotation = (truth.rotation * estimate.rotation.inverse()).scaled_axis();
    Tangent6::new(
        delta_translation.x,
        delta_translation.y,
        delta_translation.z,
        delta_rotation.x,
        delta_rotation.y,
        delta_rotation.z,
    )
}

/// The Jacobian of a transformed point with respect to a perturbation of the
/// pose: with `p = parent_from_child · point_in_child`, perturbing the pose by
/// `δ = (δt, δθ)` moves the point by `[I, −[R·point]×] δ` to first order.
pub fn point_jacobian(parent_from_child: &Pose, point_in_child: &Point3<f64>) -> Matrix3x6<f64> {
    let rotated = parent_from_child.rotation * point_in_child.coords;
    let mut jacobian = Matrix3x6::zeros();
    jacobian
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    jacobian
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(&rotated)));
    jacobian
}

/// Distance between the two translations, metres.
pub fn translation_error_m(truth: &Pose, estimate: &Pose) -> f64 {
    (truth.translation.vector - estimate.translation.vector).norm()
}

/// Angle of the relative rotation, radians.
pub fn rotation_error_rad(truth: &Pose, estimate: &Pose) -> f64 {
    truth.rotation.angle_to(&estimate.rotation)
}

/// Builds a pose from a rotation matrix and a translation.
pub fn pose_from_rotation_translation(rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> Pose {
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(rotation));
    Pose::from_parts(Translation3::from(*translation), rotation)
}

/// The quaternion as `[x, y, z, w]` (the contract's order), with `w ≥ 0`.
pub fn quaternion_xyzw(rotation: &UnitQuaternion<f64>) -> [f64; 4] {
    let q = rotation.quaternion();
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    [sign * q.i, sign * q.j, sign * q.k, sign * q.w]
}

/// A unit quaternion from `[x, y, z, w]`, or `None` when it has no length.
pub fn unit_quaternion_from_xyzw(xyzw: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(xyzw[3], xyzw[0], xyzw[1], xyzw[2]);
    if q.norm() < 1e-9 || !q.norm().is_finite() {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(q))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn some_pose() -> Pose {
        Pose::from_parts(
            Translation3::new(0.3, -0.2, 1.4),
            UnitQuaternion::from_euler_angles(0.4, -1.1, 2.0),
        )
    }

    #[test]
    fn perturbing_by_the_error_recovers_the_truth() {
        let estimate = some_pose();
        let truth = perturb(
            &estimate,
            &Tangent6::new(0.01, -0.02, 0.005, 0.03, -0.01, 0.02),
        );
        let recovered = perturb(&estimate, &pose_error(&truth, &estimate));
        assert!(translation_error_m(&truth, &recovered) < 1e-12);
        assert!(rotation_error_rad(&truth, &recovered) < 1e-12);
    }

    #[test]
    fn quaternion_round_trips_through_xyzw() {
        let pose = some_pose();
        let xyzw = quaternion_xyzw(&pose.rotation);
        assert!(xyzw[3] >= 0.0);
        let back = unit_quaternion_from_xyzw(xyzw).expect("unit quaternion");
        assert!(back.angle_to(&pose.rotation) < 1e-12);
        assert!(unit_quaternion_from_xyzw([0.0; 4]).is_none());
    }

    #[test]
    fn point_jacobian_matches_finite_differences() {
        let pose = some_pose();
        let point = Point3::new(0.2, -0.4, 0.7);
        let jacobian = point_jacobian(&pose, &point);
        for axis in 0..6 {
            let mut delta = Tangent6::zeros();
            delta[axis] = 1e-6;
            let numeric =
                (perturb(&pose, &delta) * point - perturb(&pose, &(-delta)) * point) / 2e-6;
            assert!(
                (numeric - jacobian.column(axis)).norm() < 1e-8,
                "axis {axis}"
            );
        }
    }

    #[test]
    fn skew_is_the_cross_product() {
        let a = Vector3::new(0.1, -2.0, 3.0);
        let b = Vector3::new(-1.0, 0.5, 0.25);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-12);
    }
}
