//! The user-facing contract of benchvision (`docs/interface.md` of the
//! benchmark): the rig file, the frames of its targets, intrinsics files and
//! the JSON Lines pose records.
//!
//! # Conventions
//! - Paths inside a rig file are relative to the rig file itself.
//! - Lengths in metres, angles in radians inside (degrees only where a file
//!   field says `_deg`).
//! - Marker corners are in OpenCV's order TL, TR, BR, BL, each marker upright
//!   in its target frame as the contract defines it.
//! - Poses are `parent_from_child`; covariance order (x, y, z, rot_x, rot_y,
//!   rot_z), m² and rad² (see the `geometry` crate).

mod band;
mod dictionary;
mod error;
mod gripper_tips;
mod intrinsics;
mod records;
mod rig_file;
mod target;

pub use band::{BandEntry, BandSpec, BoardArea, HsvRange, Peg, PegEntry};
pub use dictionary::{Dictionary, DictionaryKind, KALIBR_APRILGRID};
pub use error::RigError;
pub use gripper_tips::{GripperTip, GripperTips, GripperTipsRecord};
pub use intrinsics::{DistortionModel, Intrinsics};
pub use records::{BandRecord, FrameRecord, PoseRecord, ShapeErrorRecord};
pub use rig_file::{CameraEntry, CameraSpec, MarkerEntry, Rig, RigFile, TargetEntry};
pub use target::{
    square_placements, AprilGridSpec, CharucoLayout, CharucoSpec, MarkerModel, MarkerPlacement,
    TargetGeometry, TargetSpec,
};
