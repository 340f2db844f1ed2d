/// Why a calibration gave no result.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibError {
    /// An input (a file, an image, a view) that cannot be used as it is.
    #[error("{problem}: {what}")]
    BadInput { what: String, problem: String },
    /// Too little data to say anything.
    #[error("{what}: {found} usable, {needed} needed")]
    TooFewViews {
        what: String,
        found: usize,
        needed: usize,
    },
    /// A marker was never seen together with the rest.
    #[error("marker {id} is never seen together with another marker of the target")]
    MarkerNotConnected { id: u32 },
    /// A camera never sees the target in a frame that a camera placed
    /// relative to the reference also sees it in.
    #[error("camera {camera} never shares a frame with reference camera {reference} or a camera placed from it: its pose cannot be solved")]
    CameraNotConnected { camera: String, reference: String },
    /// A camera shares too few frames with the cameras placed from the reference.
    #[error("camera {camera} shares only {found} frames with the cameras placed relative to the reference, {needed} needed")]
    TooFewSharedFrames {
        camera: String,
        found: usize,
        needed: usize,
    },
    /// The optimisation did not reach a solution.
    #[error("bundle adjustment did not converge: {reason}")]
    NotConverged { reason: String },
    /// A hand-eye calibration, or its robot-pose file, gave no result.
    #[error(transparent)]
    HandEye(#[from] crate::hand_eye::HandEyeError),
    /// Registration was given too few corresponding points.
    #[error("registration needs at least {needed} corresponding points, got {found}")]
    TooFewPoints { found: usize, needed: usize },
    /// The two point sets of a registration differ in length.
    #[error("registration needs the same points in both frames: {from} in the from frame, {to} in the to frame")]
    PointCountMismatch { from: usize, to: usize },
    /// A coordinate is NaN or infinite.
    #[error("point {index} has a coordinate that is not a finite number")]
    NonFinitePoint { index: usize },
    /// The points lie on one line, so the rotation about it is free.
    #[error("the points of the {set} frame lie on one line (RMS {:.3} mm off it, less than the {:.3} mm measurement sigma): the rotation about that line is not fixed; use points that span a plane", 1e3 * spread_m, 1e3 * sigma_m)]
    CollinearPoints {
        set: String,
        spread_m: f64,
        sigma_m: f64,
    },
    /// An option has a value that makes no sense.
    #[error("{what}: {reason}")]
    InvalidOption { what: String, reason: String },
    /// A pixel and depth do not give a point in the camera frame.
    #[error("pixel ({:.2}, {:.2}) cannot be deprojected: {reason}", pixel[0], pixel[1])]
    NotDeprojectable { pixel: [f64; 2], reason: String },
    /// A target cannot be drawn on a flat sheet as the rig describes it.
    #[error("target {target:?} cannot be printed: {reason}")]
    NotPrintable { target: String, reason: String },
}
