//! Why a hand-eye calibration, or a robot-pose file, gave no result.
//!
//! Every message says what to change: a calibration that cannot be trusted
//! must fail loudly rather than write a result that looks valid.

use std::fmt;

use super::robot_poses::LengthUnit;

/// Why a hand-eye calibration gave no result.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum HandEyeError {
    /// A robot-pose file could not be used.
    #[error("{problem} at {location}: {file}")]
    RobotPoseFile {
        problem: RobotPoseProblem,
        location: Location,
        file: String,
    },
    /// No pair of views turns the robot enough to say anything.
    #[error(
        "the largest rotation between any two views is {largest_deg:.2}°, at least \
         {needed_deg:.1}° needed: turn the {moving} between views"
    )]
    TooLittleRotation {
        largest_deg: f64,
        needed_deg: f64,
        moving: String,
    },
    /// Every motion turns about (nearly) the same axis.
    #[error(
        "all rotations between views turn about one axis, {frame} axis ({:.3}, {:.3}, {:.3}) \
         (spread {spread_deg:.2}°, {needed_deg:.1}° needed): the translation of {unknown} along \
         that axis cannot be determined; add poses that rotate about another axis",
        axis[0], axis[1], axis[2]
    )]
    SingleRotationAxis {
        frame: String,
        axis: [f64; 3],
        spread_deg: f64,
        needed_deg: f64,
        unknown: String,
    },
    /// The poses are consistent only under another convention than declared.
    #[error("{diagnosis}")]
    ConventionMismatch { diagnosis: String },
    /// The poses are inconsistent under every convention tried.
    #[error(
        "{what} spreads over {translation_mm:.1} mm / {rotation_deg:.2}° across the views and no \
         convention change explains it: check that robot and target poses are synchronised \
         and belong to the same views"
    )]
    InconsistentPoses {
        what: String,
        translation_mm: f64,
        rotation_deg: f64,
    },
    /// A view has pixel observations but there is no camera model.
    #[error("view {view} observes target points but no camera model was given")]
    NoCameraModel { view: String },
    /// A view cannot be used as given.
    #[error("view {view}: {reason}")]
    InvalidView { view: String, reason: String },
    /// The joint refinement found no solution.
    #[error("hand-eye refinement failed: {reason}")]
    RefinementFailed { reason: String },
    /// An option has a value that makes no sense.
    #[error("hand-eye option {what}: {reason}")]
    InvalidOption { what: String, reason: String },
}

/// Where in a robot-pose file a problem is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A line, from 1.
    Line(usize),
    /// An entry of a JSON or YAML sequence, from 1, when its line is unknown.
    Entry(usize),
    /// The file as a whole.
    File,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(line) => write!(f, "line {line}"),
            Location::Entry(entry) => write!(f, "entry {entry}"),
            Location::File => write!(f, "file level"),
        }
    }
}

/// What is wrong with a robot pose.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum RobotPoseProblem {
    #[error("cannot read the file ({message})")]
    Unreadable { message: String },
    #[error("cannot parse ({message})")]
    Syntax { message: String },
    #[error("no robot pose in the file")]
    Empty,
    #[error("no header: a CSV file needs a first line naming its columns (e.g. frame,x,y,z,qx,qy,qz,qw)")]
    NoHeader,
    #[error("column {column} appears twice")]
    DuplicateColumn { column: String },
    #[error("unknown columns {} (known: frame, x, y, z, qx, qy, qz, qw, rx, ry, rz, roll, pitch, yaw, m00 … m33)", .columns.join(", "))]
    UnknownColumns { columns: Vec<String> },
    #[error("missing columns {} for {convention}", .columns.join(", "))]
    MissingColumns {
        columns: Vec<String>,
        convention: String,
    },
    #[error("{found} values where {expected} are expected ({what})")]
    WrongCount {
        found: usize,
        expected: usize,
        what: String,
    },
    #[error("entry is neither an object of pose keys nor a 4×4 matrix")]
    NotAPose,
    #[error("{column} = {text:?} is not a number")]
    NotANumber { column: String, text: String },
    #[error("{column} is not a finite number ({value})")]
    NotFinite { column: String, value: f64 },
    #[error("quaternion has length {norm:.6}, not 1 (±{tolerance:.0e})")]
    NonUnitQuaternion { norm: f64, tolerance: f64 },
    #[error("rotation matrix is not orthonormal (RᵀR is {deviation:.2e} off the identity, {tolerance:.0e} allowed)")]
    NotOrthonormal { deviation: f64, tolerance: f64 },
    #[error("rotation matrix is a reflection (determinant {determinant:.3})")]
    Reflection { determinant: f64 },
    #[error("the last matrix row is not (0, 0, 0, 1)")]
    NotHomogeneous,
    #[error("translation {distance:.3} {unit} from the base origin is implausible for a robot flange declared in {unit}: {hint}")]
    ImplausibleTranslation {
        distance: f64,
        unit: LengthUnit,
        hint: String,
    },
}
