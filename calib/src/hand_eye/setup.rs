//! The two hand-eye setups, and what one view contributes.

use charuco::PointObservation;
use geometry::{Pose, PoseWithCovariance};

/// Where the camera is fixed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mounting {
    /// The camera rides on the flange and looks at a target fixed in the cell.
    EyeInHand,
    /// The camera is fixed in the cell and looks at a target on the flange.
    EyeToHand,
}

impl Mounting {
    /// The contract's name of the setup.
    pub fn contract_name(self) -> &'static str {
        match self {
            Mounting::EyeInHand => "eye-in-hand",
            Mounting::EyeToHand => "eye-to-hand",
        }
    }

    /// The frame the camera is fixed to.
    pub fn camera_parent(self) -> &'static str {
        match self {
            Mounting::EyeInHand => "flange",
            Mounting::EyeToHand => "base",
        }
    }

    /// The frame the target is fixed to.
    pub fn target_parent(self) -> &'static str {
        match self {
            Mounting::EyeInHand => "base",
            Mounting::EyeToHand => "flange",
        }
    }

    /// The other setup.
    pub fn other(self) -> Mounting {
        match self {
            Mounting::EyeInHand => Mounting::EyeToHand,
            Mounting::EyeToHand => Mounting::EyeInHand,
        }
    }

    /// The robot pose seen from the target's side:
    /// `target_parent_from_camera_parent`, `base_from_flange` (eye-in-hand) or
    /// `flange_from_base` (eye-to-hand). With it both setups read
    /// `target_parent_from_target = hand · parent_from_camera · camera_from_target`,
    /// the form AX = XB solvers expect; eye-to-hand is eye-in-hand with the
    /// robot pose inverted.
    pub(crate) fn hand(self, base_from_flange: &Pose) -> Pose {
        match self {
            Mounting::EyeInHand => *base_from_flange,
            Mounting::EyeToHand => base_from_flange.inverse(),
        }
    }
}

/// A hand-eye setup: where the camera is, and the rig names of the camera
/// and the target (the child frames of the two solved transforms).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HandEyeSetup {
    pub mounting: Mounting,
    pub camera: String,
    pub target: String,
}

impl HandEyeSetup {
    /// A setup with the given camera and target names.
    pub fn new(mounting: Mounting, camera: &str, target: &str) -> HandEyeSetup {
        HandEyeSetup {
            mounting,
            camera: camera.to_string(),
            target: target.to_string(),
        }
    }

    /// The name of the solved camera transform, e.g. `flange_from_front`.
    pub fn camera_transform_name(&self) -> String {
        format!("{}_from_{}", self.mounting.camera_parent(), self.camera)
    }

    /// The name of the solved target transform, e.g. `base_from_table`.
    pub fn target_transform_name(&self) -> String {
        format!("{}_from_{}", self.mounting.target_parent(), self.target)
    }
}

/// What the camera saw of the target in one view.
// A calibration has tens of views: unboxed variants cost nothing that matters.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum TargetObservation {
    /// Target points (target frame) and their detected pixels: the
    /// refinement minimises reprojection errors.
    Points(Vec<PointObservation>),
    /// A target pose `camera_from_target` solved elsewhere, with its 6×6
    /// covariance: the refinement minimises the pose error it whitens.
    Pose(PoseWithCovariance),
}

/// One view: the robot pose the robot reported and what the camera saw.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeView {
    /// The view's name in reports (an image file name, a frame index).
    pub name: String,
    /// The robot's reported flange pose.
    pub base_from_flange: Pose,
    pub observation: TargetObservation,
}
