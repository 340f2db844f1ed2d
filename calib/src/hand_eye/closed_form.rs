//! Closed-form hand-eye solutions of AX = XB: Tsai–Lenz, Park–Martin and
//! Daniilidis, written here (OpenCV 4.6's `calibrateHandEye` is known to be
//! wrong for some methods), and the target transform they imply.
//!
//! With `hand_i = target_parent_from_camera_parent` (see
//! [`Mounting::hand`](super::Mounting)) every view satisfies
//! `target_parent_from_target = hand_i · X · camera_from_target_i` for the
//! unknown `X = parent_from_camera`. Two views `i`, `j` give one motion
//! `A X = X B` with `A = hand_j⁻¹ · hand_i` and
//! `B = camera_from_target_j · camera_from_target_i⁻¹`; all pairs are used.

mod daniilidis;
mod park_martin;
mod tsai_lenz;

use geometry::Pose;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::averaging::{mean_and_spread, PoseSpread};

/// A closed-form hand-eye method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandEyeMethod {
    /// Tsai & Lenz 1989: rotation from modified Rodrigues vectors, then
    /// translation by linear least squares.
    TsaiLenz,
    /// Park & Martin 1994: rotation as the best rotation between the motions'
    /// rotation vectors (the orthogonal polar factor), then translation.
    ParkMartin,
    /// Daniilidis 1999: rotation and translation at once from the null space
    /// of the dual-quaternion motion constraints.
    Daniilidis,
}

impl HandEyeMethod {
    /// Every method, in the order of comparison tables.
    pub const ALL: [HandEyeMethod; 3] = [
        HandEyeMethod::TsaiLenz,
        HandEyeMethod::ParkMartin,
        HandEyeMethod::Daniilidis,
    ];

    /// The method's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            HandEyeMethod::TsaiLenz => "Tsai–Lenz",
            HandEyeMethod::ParkMartin => "Park–Martin",
            HandEyeMethod::Daniilidis => "Daniilidis",
        }
    }
}

/// One closed-form solution of both transforms.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedFormEstimate {
    pub method: HandEyeMethod,
    /// `flange_from_camera` (eye-in-hand) or `base_from_camera` (eye-to-hand).
    pub parent_from_camera: Pose,
    /// `base_from_target` (eye-in-hand) or `flange_from_target` (eye-to-hand):
    /// the mean of the per-view estimates.
    pub parent_from_target: Pose,
    /// Spread of the per-view target estimates about that mean.
    pub target_spread: PoseSpread,
}

/// One relative motion `A X = X B`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Motion {
    /// `A = hand_j⁻¹ · hand_i`: the camera parent's motion.
    pub hand: Pose,
    /// `B = camera_from_target_j · camera_from_target_i⁻¹`: the camera's motion.
    pub camera: Pose,
}

/// The motions of all pairs of views.
pub(crate) fn motions(hands: &[Pose], camera_from_target: &[Pose]) -> Vec<Motion> {
    let mut motions = Vec::new();
    for i in 0..hands.len() {
        for j in i + 1..hands.len() {
            motions.push(Motion {
                hand: hands[j].inverse() * hands[i],
                camera: camera_from_target[j] * camera_from_target[i].inverse(),
            });
        }
    }
    motions
}

/// `X = parent_from_camera` by one method, or `None` when the motions do not
/// determine it.
pub(crate) fn solve_parent_from_camera(method: HandEyeMethod, motions: &[Motion]) -> Option<Pose> {
    match method {
        HandEyeMethod::TsaiLenz => tsai_lenz::solve(motions),
        HandEyeMethod::ParkMartin => park_martin::solve(motions),
        HandEyeMethod::Daniilidis => daniilidis::solve(motions),
    }
}

/// `target_parent_from_target` given X: the mean of `hand_i · X · camera_from_target_i`.
pub(crate) fn parent_from_target(
    hands: &[Pose],
    parent_from_camera: &Pose,
    camera_from_target: &[Pose],
) -> Option<(Pose, PoseSpread)> {
    let per_view: Vec<Pose> = hands
        .iter()
        .zip(camera_from_target)
        .map(|(hand, camera_from_target)| hand * parent_from_camera * camera_from_target)
        .collect();
    mean_and_spread(&per_view)
}

/// Both transforms by every method that gives an answer.
pub(crate) fn solve_all(hands: &[Pose], camera_from_target: &[Pose]) -> Vec<ClosedFormEstimate> {
    let motions = motions(hands, camera_from_target);
    HandEyeMethod::ALL
        .iter()
        .filter_map(|&method| {
            let parent_from_camera = solve_parent_from_camera(method, &motions)?;
            let (parent_from_target, target_spread) =
                parent_from_target(hands, &parent_from_camera, camera_from_target)?;
            Some(ClosedFormEstimate {
                method,
                parent_from_camera,
                parent_from_target,
                target_spread,
            })
        })
        .collect()
}

/// The translation of X given its rotation: the least-squares solution of
/// `(R_A − I) t_X = R_X t_B − t_A` over all motions.
pub(crate) fn translation_least_squares(
    motions: &[Motion],
    rotation: &UnitQuaternion<f64>,
) -> Option<Vector3<f64>> {
    let mut normal = Matrix3::zeros();
    let mut right = Vector3::zeros();
    for motion in motions {
        let coefficient =
            motion.hand.rotation.to_rotation_matrix().into_inner() - Matrix3::identity();
        let value = rotation * motion.camera.translation.vector - motion.hand.translation.vector;
        normal += coefficient.transpose() * coefficient;
        right += coefficient.transpose() * value;
    }
    normal.cholesky().map(|cholesky| cholesky.solve(&right))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Translation3;

    /// Views of an exact eye-in-hand scene: X = flange_from_camera,
    /// Y = base_from_target, camera_from_target_i = X⁻¹ · hand_i⁻¹ · Y.
    fn exact_scene() -> (Pose, Pose, Vec<Pose>, Vec<Pose>) {
        let x = Pose::from_parts(
            Translation3::new(0.05, -0.03, 0.12),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 1.4),
        );
        let y = Pose::from_parts(
            Translation3::new(0.9, 0.2, -0.1),
            UnitQuaternion::from_euler_angles(0.0, 0.05, -0.6),
        );
        let hands: Vec<Pose> = [
            (0.5, 0.1, 0.6, 3.0, 0.2, 0.1),
            (0.6, -0.1, 0.5, 2.6, -0.3, 0.9),
            (0.4, 0.2, 0.7, -2.9, 0.4, -0.7),
            (0.55, 0.0, 0.65, 2.8, 0.1, 2.0),
            (0.45, -0.2, 0.55, -2.7, -0.2, -1.5),
        ]
        .iter()
        .map(|&(x, y, z, roll, pitch, yaw)| {
            Pose::from_parts(
                Translation3::new(x, y, z),
                UnitQuaternion::from_euler_angles(roll, pitch, yaw),
            )
        })
        .collect();
        let cameras = hands
            .iter()
            .map(|hand| x.inverse() * hand.inverse() * y)
            .collect();
        (x, y, hands, cameras)
    }

    #[test]
    fn every_method_recovers_an_exact_scene() {
        let (x, y, hands, cameras) = exact_scene();
        let estimates = solve_all(&hands, &cameras);
        assert_eq!(estimates.len(), 3);
        for estimate in estimates {
            let name = estimate.method.name();
            assert!(
                geometry::translation_error_m(&x, &estimate.parent_from_camera) < 1e-9,
                "{name}"
            );
            assert!(
                geometry::rotation_error_rad(&x, &estimate.parent_from_camera) < 1e-9,
                "{name}"
            );
            assert!(geometry::translation_error_m(&y, &estimate.parent_from_target) < 1e-9);
            assert!(estimate.target_spread.translation_m < 1e-9);
        }
    }
}
