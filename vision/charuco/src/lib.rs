//! Marker and ChArUco detection with sub-pixel corners, and joint target
//! poses with covariance.
//!
//! # Conventions
//! - Board and target frames are the contract's (`rig` crate); for
//!   `layout = "opencv"` the board frame equals OpenCV 4.6's `CharucoBoard`
//!   object-point frame.
//! - Marker corners in aruco order (TL, TR, BR, BL), raw distorted pixels,
//!   OpenCV's pixel convention (integer coordinates are pixel centres).
//! - Poses are `parent_from_child`; covariance order (x, y, z, rot_x, rot_y,
//!   rot_z), m²/rad², errors about the parent's axes (`geometry` crate).

mod apriltags;
mod candidates;
mod chess_lattice;
mod cv_adapter;
mod decode;
mod detector;
mod dictionary;
mod edge_lines;
mod error;
mod gray_image;
mod homography;
mod pnp;
mod saddle;

pub use apriltags::{AprilTagSearch, TagCrop};
pub use candidates::{add_quads, find_quads, CandidateParams, Quad, ThresholdPass};
pub use decode::{code_agreement, decode_quad, CodeAgreement, DecodedMarker, MarkerPolarity};
pub use detector::{
    CharucoCorner, DetectorParams, ImageDetections, LensKnowledge, MarkerDetection, RigDetector,
    TargetOutcome, TargetResult,
};
pub use dictionary::{draw_marker_cells, opencv_dictionary, CodeBook, CodeMatch};
pub use edge_lines::{refine_corners, EdgeGeometry};
pub use error::CharucoError;
pub use gray_image::GrayImage;
pub use pnp::{
    solve_pose, solve_pose_candidates, solve_single_marker_pose, PointObservation, PoseEstimate,
    PoseRejection, PoseSolverParams,
};
pub use saddle::{refine_saddle, SaddleWindow};
