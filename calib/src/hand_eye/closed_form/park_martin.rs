//! Park & Martin, "Robot sensor calibration: solving AX = XB on the
//! Euclidean group", IEEE Trans. Robotics and Automation 10(5), 1994.

use geometry::Pose;
use nalgebra::{Matrix3, Translation3};

use super::{translation_least_squares, Motion};
use crate::hand_eye::averaging::nearest_rotation;

/// X from all motions: the rotation vectors satisfy `α = R_X β`, so R_X is
/// the orthogonal polar factor of `Σ α βᵀ` (Park–Martin's `(MᵀM)^(-1/2) Mᵀ`
/// with `M = Σ β αᵀ`, computed by SVD so it also holds when `M` is nearly
/// singular), then the translation by least squares.
pub(super) fn solve(motions: &[Motion]) -> Option<Pose> {
    let correlation: Matrix3<f64> = motions
        .iter()
        .map(|motion| {
            motion.hand.rotation.scaled_axis() * motion.camera.rotation.scaled_axis().transpose()
        })
        .sum();
    let rotation = nearest_rotation(&correlation)?;
    let translation = translation_least_squares(motions, &rotation)?;
    Some(Pose::from_parts(Translation3::from(translation), rotation))
}
