//! Camera intrinsics from views of a planar target (a ChArUco board or a
//! plain chessboard): the views worth using, where in the image their
//! corners fell, and OpenCV's calibration with outlier views rejected.
//!
//! # Conventions
//! - Pixels in OpenCV's convention (integer coordinates are pixel centres).
//! - Target points in the target's own frame (the contract's board frame),
//!   metres, all in its z = 0 plane.

mod board_views;
mod coverage;
mod cv_calibrate;
mod select;
mod solve;

pub use board_views::{
    candidate, guess_intrinsics, sharpness, BoardCorners, BoardViewDetector, Chessboard,
};
pub use coverage::Coverage;
pub use select::{select_views, SkippedView, ViewCandidate, MIN_CORNERS_PER_VIEW};
pub use solve::{calibrate_intrinsics, IntrinsicsOptions, IntrinsicsResult, LensModel};

use nalgebra::{Point2, Point3};

/// One corner of the target seen in one view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarCorner {
    /// The corner's id on the target (ChArUco corner id, chessboard index).
    pub id: u32,
    pub in_target: Point3<f64>,
    pub pixel: Point2<f64>,
}

/// The corners of one view (image) of the target.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationView {
    /// The image's name, for reports.
    pub name: String,
    pub corners: Vec<PlanarCorner>,
}
