//! The rig tracker: from the images of one instant to every pose in the
//! reference (table) frame.
//!
//! # Conventions
//! - Poses are `parent_from_child`; the parent of every published pose is the
//!   rig's `reference` target.
//! - Covariances follow the `geometry` crate (errors about the parent's axes).
//! - A target appears in a frame's record only when it was measured in that
//!   frame: nothing is carried over from earlier frames. The one exception
//!   is declared: a static camera's own pose is fused over time and places
//!   the frames whose board is unreadable (`fused_cameras` in the record).

mod annotate;
mod band;
mod camera_relations;
mod filter;
mod static_camera;
mod tracker;

pub use annotate::{annotate_band, annotate_image};
pub use band::{TARGET_HAUSDORFF_MM, TOUCH_TOLERANCE_M};
pub use camera_relations::CameraRelations;
pub use filter::{FilterOutput, FilterParams, MotionModel, PoseFilter, GATE_CHI2_6};
pub use static_camera::{StaticCamera, StaticUpdate, BUMP_GATE};
pub use tracker::{CameraView, FrameWarning, RigTracker, TrackedFrame, TrackerError};
