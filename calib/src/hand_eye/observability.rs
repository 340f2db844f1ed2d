//! Whether the robot poses can determine the camera transform at all: enough
//! views, enough rotation, and rotations about more than one axis.
//!
//! A motion `A` rotating about axis `n` (in the camera's parent frame) says
//! nothing about the translation of `parent_from_camera` along `n`: the
//! constraint `(R_A − I) t_X = …` has `n` in its null space. Only motions
//! about different axes together fix all of `t_X`.

use geometry::Pose;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::error::HandEyeError;
use super::Mounting;
use crate::CalibError;

/// Two motions about different axes need three poses.
pub(crate) const MIN_VIEWS: usize = 3;
/// Rotations below this between every two views are lost in robot and
/// target-pose noise (0.01°–0.1°) to the point where the axis of each motion,
/// and so the translation, is unknown to tens of percent.
const MIN_ROTATION_RAD: f64 = 3.0 * std::f64::consts::PI / 180.0;
/// Below this RMS angle of the motions' axes about their common axis, the
/// translation along that axis is ≳ 30× (1/sin 2°) less precise than across
/// it: no longer a calibration worth writing down.
const MIN_AXIS_SPREAD_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// An axis within this angle of a frame axis is also named by it.
const NAMED_AXIS_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// How much the robot turned between the views.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSummary {
    /// Pairs of views (motions) considered.
    pub motions: usize,
    /// Largest rotation between two views, radians.
    pub largest_rotation_rad: f64,
    /// Median rotation between two views, radians.
    pub median_rotation_rad: f64,
    /// RMS angle of the motions' rotation axes about their dominant axis,
    /// radians (0 when all turn about one axis).
    pub axis_spread_rad: f64,
}

/// Checks that the hands (`target_parent_from_camera_parent` per view) turn
/// enough, about enough axes, for `parent_from_camera` to be determined.
pub(crate) fn check_observability(
    hands: &[Pose],
    mounting: Mounting,
) -> Result<MotionSummary, CalibError> {
    if hands.len() < MIN_VIEWS {
        return Err(CalibError::TooFewViews {
            what: "hand-eye views with a target pose".to_string(),
            found: hands.len(),
            needed: MIN_VIEWS,
        });
    }
    let mut angles = Vec::new();
    let mut scatter = Matrix3::zeros();
    let mut turning = 0usize;
    for i in 0..hands.len() {
        for j in i + 1..hands.len() {
            // The rotation of A = hand_j⁻¹ · hand_i, its axis in the camera parent's frame.
            let rotation = hands[j].rotation.inverse() * hands[i].rotation;
            let angle = rotation.angle();
            angles.push(angle);
            if angle >= MIN_ROTATION_RAD {
                if let Some(axis) = rotation.axis() {
                    scatter += axis.into_inner() * axis.into_inner().transpose();
                    turning += 1;
                }
            }
        }
    }
    angles.sort_by(f64::total_cmp);
    let largest = angles.last().copied().unwrap_or(0.0);
    let median = angles[angles.len() / 2];
    if largest < MIN_ROTATION_RAD || turning == 0 {
        return Err(HandEyeError::TooLittleRotation {
            largest_deg: largest.to_degrees(),
            needed_deg: MIN_ROTATION_RAD.to_degrees(),
            moving: match mounting {
                Mounting::EyeInHand => "camera (the flange)".to_string(),
                Mounting::EyeToHand => "target (the flange)".to_string(),
            },
        }
        .into());
    }
    let eigen = SymmetricEigen::new(scatter / turning as f64);
    let (dominant, largest_eigenvalue) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(index, value)| (eigen.eigenvectors.column(index).into_owned(), *value))
        .unwrap_or((Vector3::z(), 1.0));
    let axis_spread = (1.0 - largest_eigenvalue).max(0.0).sqrt().min(1.0).asin();
    if axis_spread < MIN_AXIS_SPREAD_RAD {
        return Err(HandEyeError::SingleRotationAxis {
            frame: describe_frame(mounting, &dominant),
            axis: signed_axis(&dominant),
            spread_deg: axis_spread.to_degrees(),
            needed_deg: MIN_AXIS_SPREAD_RAD.to_degrees(),
            unknown: format!("{}_from_camera", mounting.camera_parent()),
        }
        .into());
    }
    Ok(MotionSummary {
        motions: angles.len(),
        largest_rotation_rad: largest,
        median_rotation_rad: median,
        axis_spread_rad: axis_spread,
    })
}

/// The axis with its largest component positive (an axis has no sign), and
/// components below the printed precision set to zero (no "-0.000").
fn signed_axis(axis: &Vector3<f64>) -> [f64; 3] {
    let largest = axis.iamax();
    let sign = if axis[largest] < 0.0 { -1.0 } else { 1.0 };
    let clean = |value: f64| {
        if value.abs() < 5e-4 {
            0.0
        } else {
            sign * value
        }
    };
    [clean(axis.x), clean(axis.y), clean(axis.z)]
}

/// "flange" or "flange (≈ z)" when the axis is close to one of the frame's.
fn describe_frame(mounting: Mounting, axis: &Vector3<f64>) -> String {
    let frame = mounting.camera_parent();
    let largest = axis.iamax();
    if axis[largest].abs() >= NAMED_AXIS_RAD.cos() {
        format!("{frame} (≈ {})", ["x", "y", "z"][largest])
    } else {
        frame.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn hand(roll: f64, pitch: f64, yaw: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(0.5, 0.1 * yaw, 0.4),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    #[test]
    fn accepts_rotations_about_several_axes() {
        let hands = [
            hand(0.0, 0.0, 0.0),
            hand(0.4, 0.0, 0.1),
            hand(0.0, 0.5, -0.3),
        ];
        let summary = check_observability(&hands, Mounting::EyeInHand).expect("observable");
        assert_eq!(summary.motions, 3);
        assert!(summary.axis_spread_rad > MIN_AXIS_SPREAD_RAD);
    }

    #[test]
    fn refuses_rotations_about_one_axis_and_names_it() {
        let hands = [
            hand(0.0, 0.0, 0.0),
            hand(0.0, 0.0, 0.5),
            hand(0.0, 0.0, -0.7),
        ];
        let error = check_observability(&hands, Mounting::EyeInHand).expect_err("refused");
        let message = error.to_string();
        assert!(
            message.contains("flange (≈ z) axis (0.000, 0.000, 1.000)"),
            "{message}"
        );
        assert!(message.contains("flange_from_camera"), "{message}");
    }

    #[test]
    fn refuses_too_little_rotation_and_too_few_views() {
        let hands = [
            hand(0.0, 0.0, 0.0),
            hand(0.01, 0.0, 0.0),
            hand(0.0, 0.02, 0.0),
        ];
        assert!(matches!(
            check_observability(&hands, Mounting::EyeToHand),
            Err(CalibError::HandEye(HandEyeError::TooLittleRotation { .. }))
        ));
        assert!(matches!(
            check_observability(&hands[..2], Mounting::EyeToHand),
            Err(CalibError::TooFewViews { .. })
        ));
    }
}
