//! Tsai & Lenz, "A new technique for fully autonomous and efficient 3D
//! robotics hand/eye calibration", IEEE Trans. Robotics and Automation 5(3), 1989.

use geometry::{skew, Pose};
use nalgebra::{Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::{translation_least_squares, Motion};

/// The modified Rodrigues vector `2 sin(θ/2) · axis`, angle in [0, π].
fn modified_rodrigues(rotation: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = rotation.quaternion();
    let sign = if q.w < 0.0 { -1.0 } else { 1.0 };
    2.0 * sign * q.vector()
}

/// X from all motions. With `p_A = R_X p_B` for the modified Rodrigues
/// vectors, the Cayley relation gives `[p_A + p_B]× g = p_B − p_A` for the
/// Gibbs vector `g = tan(θ_X/2) · axis` of X, solved by least squares; the
/// rotation `(1, g)/|(1, g)|` equals Tsai's `P' → P → R` chain.
pub(super) fn solve(motions: &[Motion]) -> Option<Pose> {
    let mut normal = Matrix3::zeros();
    let mut right = Vector3::zeros();
    for motion in motions {
        let hand = modified_rodrigues(&motion.hand.rotation);
        let camera = modified_rodrigues(&motion.camera.rotation);
        let coefficient = skew(&(hand + camera));
        normal += coefficient.transpose() * coefficient;
        right += coefficient.transpose() * (camera - hand);
    }
    let gibbs = normal.cholesky()?.solve(&right);
    let rotation = UnitQuaternion::from_quaternion(Quaternion::new(1.0, gibbs.x, gibbs.y, gibbs.z));
    let translation = translation_least_squares(motions, &rotation)?;
    Some(Pose::from_parts(Translation3::from(translation), rotation))
}
