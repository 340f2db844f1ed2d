//! Robot poses `base_from_flange` from CSV, JSON, YAML and plain-text files.
//!
//! The unit of the translations and the rotation convention are declared in
//! [`RobotPoseOptions`], never guessed: a file in millimetres read as metres
//! is refused rather than silently scaled, and when a header names columns of
//! several conventions (say both `qx,qy,qz,qw` and `roll,pitch,yaw`) the
//! declared one is read. Named columns may come in any order; unnamed numbers
//! (plain-text lines, JSON arrays) are read in the declared convention's order.
//!
//! Accepted layouts:
//! - CSV with a header: `frame,x,y,z,qx,qy,qz,qw` (any order, `frame`
//!   optional), `x,y,z,rx,ry,rz` (axis-angle), `x,y,z,roll,pitch,yaw`,
//!   or `m00 … m23` (`m30 … m33` optional), `#` comments;
//! - JSON: an array of objects with the same keys, of 4×4 (or 3×4) nested
//!   matrices, or of flat number arrays; one object is one pose;
//! - YAML: the same, or one file per pose (`x: … qw: …`, see
//!   [`read_robot_pose_folder`]);
//! - plain text: one pose per line, whitespace-separated numbers (16 for a
//!   row-major 4×4 matrix).
//!
//! Every problem names the file and the line (JSON/YAML entries whose line
//! cannot be found are named by their position).

mod locate;
mod record;
mod structured;
mod text;

use std::fmt;
use std::path::Path;

use geometry::Pose;

use super::error::{HandEyeError, Location, RobotPoseProblem};
use crate::CalibError;
use record::Located;

/// A flange stays at least this far from its base origin in some pose of
/// any calibration (the base origin lies inside the robot's foot): a file
/// declared in millimetres whose translations all stay below it is in metres.
const MIN_FLANGE_DISTANCE_M: f64 = 0.02;

/// The unit of the translations in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LengthUnit {
    Metres,
    Millimetres,
}

impl LengthUnit {
    /// Metres in one unit.
    pub fn metres_per_unit(self) -> f64 {
        match self {
            LengthUnit::Metres => 1.0,
            LengthUnit::Millimetres => 1e-3,
        }
    }
}

impl fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LengthUnit::Metres => "m",
            LengthUnit::Millimetres => "mm",
        })
    }
}

/// The unit of axis-angle and roll/pitch/yaw angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AngleUnit {
    Radians,
    Degrees,
}

impl AngleUnit {
    /// Radians in one unit.
    pub fn radians_per_unit(self) -> f64 {
        match self {
            AngleUnit::Radians => 1.0,
            AngleUnit::Degrees => std::f64::consts::PI / 180.0,
        }
    }
}

/// The order of unnamed quaternion components.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuaternionOrder {
    /// `qx qy qz qw` (ROS, Eigen's `coeffs()`).
    Xyzw,
    /// `qw qx qy qz` (Hamilton's order, many robot controllers).
    Wxyz,
}

/// How the rotation of a robot pose is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotationConvention {
    /// A unit quaternion: columns `qx, qy, qz, qw` in any order; the order
    /// applies to unnamed numbers (`x y z` then the quaternion).
    Quaternion(QuaternionOrder),
    /// A rotation vector (axis × angle): columns `rx, ry, rz`.
    AxisAngle(AngleUnit),
    /// ROS fixed-axis roll, pitch, yaw: `R = Rz(yaw) · Ry(pitch) · Rx(roll)`;
    /// columns `roll, pitch, yaw`.
    RollPitchYaw(AngleUnit),
    /// A homogeneous matrix: columns `m00 … m23` (`m30 … m33` optional), or
    /// 16 (or 12) unnamed numbers row-major.
    Matrix,
}

impl fmt::Display for RotationConvention {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RotationConvention::Quaternion(QuaternionOrder::Xyzw) => f.write_str("quaternion xyzw"),
            RotationConvention::Quaternion(QuaternionOrder::Wxyz) => f.write_str("quaternion wxyz"),
            RotationConvention::AxisAngle(unit) => write!(f, "axis-angle ({unit:?})"),
            RotationConvention::RollPitchYaw(unit) => write!(f, "roll/pitch/yaw ({unit:?})"),
            RotationConvention::Matrix => f.write_str("row-major 4×4 matrix"),
        }
    }
}

/// How to read a robot-pose file: both choices are the caller's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RobotPoseOptions {
    pub length_unit: LengthUnit,
    pub rotation: RotationConvention,
}

impl RobotPoseOptions {
    /// Options with a declared unit and rotation convention.
    pub fn new(length_unit: LengthUnit, rotation: RotationConvention) -> RobotPoseOptions {
        RobotPoseOptions {
            length_unit,
            rotation,
        }
    }
}

/// One robot pose of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPose {
    /// The `frame` column, or the pose's index from 0 (the file stem for one
    /// file per pose).
    pub frame: String,
    /// Metres.
    pub base_from_flange: Pose,
}

/// The layout of a robot-pose file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotPoseFormat {
    Csv,
    Json,
    Yaml,
    /// Whitespace-separated numbers, one pose per line.
    Text,
}

impl RobotPoseFormat {
    /// The format of a file by its extension (`.csv`, `.json`, `.yaml`/`.yml`;
    /// anything else is plain text).
    pub fn from_path(path: &Path) -> RobotPoseFormat {
        let extension = path
            .extension()
            .and_then(|extension| extension.to_str())
            .map(str::to_ascii_lowercase);
        match extension.as_deref() {
            Some("csv") => RobotPoseFormat::Csv,
            Some("json") => RobotPoseFormat::Json,
            Some("yaml" | "yml") => RobotPoseFormat::Yaml,
            _ => RobotPoseFormat::Text,
        }
    }
}

/// Reads the robot poses of one file, its format by its extension.
pub fn read_robot_poses(
    path: &Path,
    options: &RobotPoseOptions,
) -> Result<Vec<RobotPose>, CalibError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| {
        file_error(
            &file,
            Located::new(
                Location::File,
                RobotPoseProblem::Unreadable {
                    message: error.to_string(),
                },
            ),
        )
    })?;
    parse_robot_poses(&text, RobotPoseFormat::from_path(path), &file, options)
}

/// Parses robot poses from `text`; `file` names it in errors.
pub fn parse_robot_poses(
    text: &str,
    format: RobotPoseFormat,
    file: &str,
    options: &RobotPoseOptions,
) -> Result<Vec<RobotPose>, CalibError> {
    parse(text, format, options, None).map_err(|located| file_error(file, located))
}

/// Reads a folder with one YAML or JSON file per pose, in file-name order;
/// a pose without a `frame` key is named by its file's stem.
pub fn read_robot_pose_folder(
    folder: &Path,
    options: &RobotPoseOptions,
) -> Result<Vec<RobotPose>, CalibError> {
    let folder_name = folder.display().to_string();
    let unreadable = |message: String| {
        file_error(
            &folder_name,
            Located::new(Location::File, RobotPoseProblem::Unreadable { message }),
        )
    };
    let mut paths = Vec::new();
    for entry in std::fs::read_dir(folder).map_err(|error| unreadable(error.to_string()))? {
        let path = entry.map_err(|error| unreadable(error.to_string()))?.path();
        if matches!(
            RobotPoseFormat::from_path(&path),
            RobotPoseFormat::Yaml | RobotPoseFormat::Json
        ) {
            paths.push(path);
        }
    }
    paths.sort();
    let mut poses = Vec::new();
    for path in &paths {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| {
            file_error(
                &file,
                Located::new(
                    Location::File,
                    RobotPoseProblem::Unreadable {
                        message: error.to_string(),
                    },
                ),
            )
        })?;
        let stem = path
            .file_stem()
            .map(|stem| stem.to_string_lossy().into_owned());
        let parsed = parse(&text, RobotPoseFormat::from_path(path), options, stem)
            .map_err(|located| file_error(&file, located))?;
        poses.extend(parsed);
    }
    if poses.is_empty() {
        return Err(file_error(
            &folder_name,
            Located::new(Location::File, RobotPoseProblem::Empty),
        ));
    }
    Ok(poses)
}

fn file_error(file: &str, located: Located) -> CalibError {
    CalibError::HandEye(HandEyeError::RobotPoseFile {
        problem: located.problem,
        location: located.location,
        file: file.to_string(),
    })
}

/// Parses and checks one file's poses; `stem` names a lone unnamed pose.
fn parse(
    text: &str,
    format: RobotPoseFormat,
    options: &RobotPoseOptions,
    stem: Option<String>,
) -> Result<Vec<RobotPose>, Located> {
    let records = match format {
        RobotPoseFormat::Csv => text::csv_records(text, options.rotation)?,
        RobotPoseFormat::Text => text::whitespace_records(text, options.rotation)?,
        RobotPoseFormat::Json => structured::json_records(text, options.rotation)?,
        RobotPoseFormat::Yaml => structured::yaml_records(text, options.rotation)?,
    };
    if records.is_empty() {
        return Err(Located::new(Location::File, RobotPoseProblem::Empty));
    }
    let lone = records.len() == 1;
    let mut poses = Vec::with_capacity(records.len());
    for (index, record) in records.iter().enumerate() {
        let default_frame = match (&stem, lone) {
            (Some(stem), true) => stem.clone(),
            (Some(stem), false) => format!("{stem}#{index}"),
            (None, _) => index.to_string(),
        };
        poses.push(record::pose_from_record(record, default_frame, options)?);
    }
    check_not_metres_declared_as_millimetres(&records, &poses, options)?;
    Ok(poses)
}

/// Refuses a file declared in millimetres whose flange never leaves a
/// couple of centimetres around the base origin: its numbers are metres.
fn check_not_metres_declared_as_millimetres(
    records: &[record::Record],
    poses: &[RobotPose],
    options: &RobotPoseOptions,
) -> Result<(), Located> {
    if options.length_unit != LengthUnit::Millimetres {
        return Ok(());
    }
    let farthest = poses
        .iter()
        .zip(records)
        .map(|(pose, record)| (pose.base_from_flange.translation.vector.norm(), record))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match farthest {
        Some((distance_m, record)) if distance_m < MIN_FLANGE_DISTANCE_M => Err(Located::new(
            record.location,
            RobotPoseProblem::ImplausibleTranslation {
                distance: distance_m / LengthUnit::Millimetres.metres_per_unit(),
                unit: LengthUnit::Millimetres,
                hint: format!(
                    "no pose is farther than {:.0} mm from the base, the file looks like metres \
                     (declare LengthUnit::Metres)",
                    MIN_FLANGE_DISTANCE_M * 1e3
                ),
            },
        )),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn options(rotation: RotationConvention) -> RobotPoseOptions {
        RobotPoseOptions::new(LengthUnit::Metres, rotation)
    }

    fn problem_of(result: Result<Vec<RobotPose>, CalibError>) -> (RobotPoseProblem, Location) {
        match result {
            Err(CalibError::HandEye(HandEyeError::RobotPoseFile {
                problem, location, ..
            })) => (problem, location),
            other => panic!("expected a robot-pose file error, got {other:?}"),
        }
    }

    fn expected_pose() -> Pose {
        Pose::from_parts(
            Translation3::new(0.4, -0.1, 0.6),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        )
    }

    fn assert_close(pose: &Pose, expected: &Pose) {
        assert!((pose.translation.vector - expected.translation.vector).norm() < 1e-9);
        assert!(pose.rotation.angle_to(&expected.rotation) < 1e-9);
    }

    #[test]
    fn reads_every_rotation_convention_to_the_same_pose() {
        let pose = expected_pose();
        let t = pose.translation.vector;
        let q = pose.rotation;
        let rotation_vector = q.scaled_axis();
        let (roll, pitch, yaw) = q.euler_angles();
        let m = pose.to_homogeneous();
        let matrix_row: Vec<String> = (0..12).map(|i| m[(i / 4, i % 4)].to_string()).collect();
        let matrix_header: Vec<String> = (0..12).map(|i| format!("m{}{}", i / 4, i % 4)).collect();
        let cases = [
            (
                format!(
                    "frame,qw,x,y,z,qx,qy,qz\nimg7,{},{},{},{},{},{},{}\n",
                    q.w, t.x, t.y, t.z, q.i, q.j, q.k
                ),
                RotationConvention::Quaternion(QuaternionOrder::Xyzw),
            ),
            (
                format!(
                    "x,y,z,rx,ry,rz\n{},{},{},{},{},{}\n",
                    t.x,
                    t.y,
                    t.z,
                    rotation_vector.x.to_degrees(),
                    rotation_vector.y.to_degrees(),
                    rotation_vector.z.to_degrees()
                ),
                RotationConvention::AxisAngle(AngleUnit::Degrees),
            ),
            (
                format!(
                    "x,y,z,roll,pitch,yaw,qx,qy,qz,qw\n{},{},{},{roll},{pitch},{yaw},9,9,9,9\n",
                    t.x, t.y, t.z
                ),
                RotationConvention::RollPitchYaw(AngleUnit::Radians),
            ),
            (
                format!("{}\n{}\n", matrix_header.join(","), matrix_row.join(",")),
                RotationConvention::Matrix,
            ),
        ];
        for (text, rotation) in cases {
            let poses =
                parse_robot_poses(&text, RobotPoseFormat::Csv, "poses.csv", &options(rotation))
                    .unwrap_or_else(|error| panic!("{rotation}: {error}"));
            assert_eq!(poses.len(), 1);
            assert_close(&poses[0].base_from_flange, &pose);
        }
    }

    #[test]
    fn roll_pitch_yaw_is_ros_fixed_axis() {
        let text = "x,y,z,roll,pitch,yaw\n0,0,0,10,20,30\n";
        let poses = parse_robot_poses(
            text,
            RobotPoseFormat::Csv,
            "rpy.csv",
            &options(RotationConvention::RollPitchYaw(AngleUnit::Degrees)),
        )
        .expect("reads");
        let r = |axis: Vector3<f64>, degrees: f64| {
            UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(axis),
                degrees.to_radians(),
            )
        };
        let expected = r(Vector3::z(), 30.0) * r(Vector3::y(), 20.0) * r(Vector3::x(), 10.0);
        assert!(poses[0].base_from_flange.rotation.angle_to(&expected) < 1e-12);
    }

    #[test]
    fn reads_json_yaml_and_plain_text() {
        let pose = expected_pose();
        let m = pose.to_homogeneous();
        let rows: Vec<String> = (0..4)
            .map(|r| {
                format!(
                    "[{}, {}, {}, {}]",
                    m[(r, 0)],
                    m[(r, 1)],
                    m[(r, 2)],
                    m[(r, 3)]
                )
            })
            .collect();
        let json_matrices = format!("[\n  [{}],\n  [{}]\n]", rows.join(","), rows.join(","));
        let q = pose.rotation;
        let t = pose.translation.vector;
        let json_objects = format!(
            r#"[{{"frame": 3, "x": {}, "y": {}, "z": {}, "qx": {}, "qy": {}, "qz": {}, "qw": {}}}]"#,
            t.x, t.y, t.z, q.i, q.j, q.k, q.w
        );
        let yaml_one = format!(
            "x: {}\ny: {}\nz: {}\nqx: {}\nqy: {}\nqz: {}\nqw: {}\n",
            t.x, t.y, t.z, q.i, q.j, q.k, q.w
        );
        let plain: Vec<String> = (0..16).map(|i| m[(i / 4, i % 4)].to_string()).collect();
        let plain = format!("# base_from_flange\n{}\n", plain.join("\t"));
        let quaternion = options(RotationConvention::Quaternion(QuaternionOrder::Xyzw));
        let matrix = options(RotationConvention::Matrix);
        let cases = [
            (json_matrices, RobotPoseFormat::Json, quaternion, 2),
            (json_objects, RobotPoseFormat::Json, quaternion, 1),
            (yaml_one, RobotPoseFormat::Yaml, quaternion, 1),
            (plain, RobotPoseFormat::Text, matrix, 1),
        ];
        for (text, format, options, count) in cases {
            let poses = parse_robot_poses(&text, format, "poses", &options)
                .unwrap_or_else(|error| panic!("{format:?}: {error}"));
            assert_eq!(poses.len(), count, "{format:?}");
            for found in &poses {
                assert_close(&found.base_from_flange, &pose);
            }
        }
    }

    #[test]
    fn unnamed_quaternions_follow_the_declared_order() {
        let text = "0.1 0.2 0.3 0.0 0.0 1.0 0.0\n";
        let xyzw = parse_robot_poses(
            text,
            RobotPoseFormat::Text,
            "t.txt",
            &options(RotationConvention::Quaternion(QuaternionOrder::Xyzw)),
        )
        .expect("reads");
        let wxyz = parse_robot_poses(
            text,
            RobotPoseFormat::Text,
            "t.txt",
            &options(RotationConvention::Quaternion(QuaternionOrder::Wxyz)),
        )
        .expect("reads");
        // xyzw: a half turn about z; wxyz: a half turn about y.
        let half_turn_z = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::PI);
        let half_turn_y = UnitQuaternion::from_euler_angles(0.0, std::f64::consts::PI, 0.0);
        assert!(xyzw[0].base_from_flange.rotation.angle_to(&half_turn_z) < 1e-12);
        assert!(wxyz[0].base_from_flange.rotation.angle_to(&half_turn_y) < 1e-12);
    }

    #[test]
    fn names_the_line_of_a_bad_value() {
        let quaternion = options(RotationConvention::Quaternion(QuaternionOrder::Xyzw));
        let text =
            "frame,x,y,z,qx,qy,qz,qw\n# comment\n0,0.1,0.2,0.3,0,0,0,1\n1,0.1,nan,0.3,0,0,0,1\n";
        let (problem, location) = problem_of(parse_robot_poses(
            text,
            RobotPoseFormat::Csv,
            "p.csv",
            &quaternion,
        ));
        assert_eq!(location, Location::Line(4));
        assert!(matches!(problem, RobotPoseProblem::NotFinite { ref column, .. } if column == "y"));

        let text = "x,y,z,qx,qy,qz,qw\n0.1,0.2,0.3,0,0,0,0.9\n";
        let (problem, location) = problem_of(parse_robot_poses(
            text,
            RobotPoseFormat::Csv,
            "p.csv",
            &quaternion,
        ));
        assert_eq!(location, Location::Line(2));
        assert!(matches!(
            problem,
            RobotPoseProblem::NonUnitQuaternion { .. }
        ));

        let text = "x,y,z,qx,qy,qz\n";
        let (problem, location) = problem_of(parse_robot_poses(
            text,
            RobotPoseFormat::Csv,
            "p.csv",
            &quaternion,
        ));
        assert_eq!(location, Location::Line(1));
        assert!(
            matches!(problem, RobotPoseProblem::MissingColumns { ref columns, .. } if columns == &["qw"])
        );

        let text = "x,y,z,qx,qy,qz,qw,speed\n";
        let (problem, _) = problem_of(parse_robot_poses(
            text,
            RobotPoseFormat::Csv,
            "p.csv",
            &quaternion,
        ));
        assert!(
            matches!(problem, RobotPoseProblem::UnknownColumns { ref columns } if columns == &["speed"])
        );

        let text = "[\n {\"x\": 0.1, \"y\": 0.2, \"z\": 0.3, \"qx\": 0, \"qy\": 0, \"qz\": 0, \"qw\": 1},\n\n {\"x\": 0.1, \"y\": \"a\", \"z\": 0.3, \"qx\": 0, \"qy\": 0, \"qz\": 0, \"qw\": 1}\n]";
        let (problem, location) = problem_of(parse_robot_poses(
            text,
            RobotPoseFormat::Json,
            "p.json",
            &quaternion,
        ));
        assert_eq!(location, Location::Line(4));
        assert!(matches!(problem, RobotPoseProblem::NotANumber { .. }));

        let text = "- {x: 0.1, y: 0.2, z: 0.3, qx: 0, qy: 0, qz: 0, qw: 1}\n- {x: .nan, y: 0.2, z: 0.3, qx: 0, qy: 0, qz: 0, qw: 1}\n";
        let (problem, location) = problem_of(parse_robot_poses(
            text,
            RobotPoseFormat::Yaml,
            "p.yaml",
            &quaternion,
        ));
        assert_eq!(location, Location::Line(2));
        assert!(matches!(problem, RobotPoseProblem::NotFinite { .. }));
    }

    #[test]
    fn refuses_matrices_that_are_not_rotations() {
        let matrix = options(RotationConvention::Matrix);
        let scaled = "1.01 0 0 0.5  0 1 0 0  0 0 1 0.5  0 0 0 1\n";
        let (problem, _) = problem_of(parse_robot_poses(
            scaled,
            RobotPoseFormat::Text,
            "m.txt",
            &matrix,
        ));
        assert!(matches!(problem, RobotPoseProblem::NotOrthonormal { .. }));
        let mirrored = "-1 0 0 0.5  0 1 0 0  0 0 1 0.5  0 0 0 1\n";
        let (problem, _) = problem_of(parse_robot_poses(
            mirrored,
            RobotPoseFormat::Text,
            "m.txt",
            &matrix,
        ));
        assert!(matches!(problem, RobotPoseProblem::Reflection { .. }));
        let short = "1 0 0 0.5  0 1 0 0  0 0 1\n";
        let (problem, location) = problem_of(parse_robot_poses(
            short,
            RobotPoseFormat::Text,
            "m.txt",
            &matrix,
        ));
        assert_eq!(location, Location::Line(1));
        assert!(matches!(
            problem,
            RobotPoseProblem::WrongCount { found: 11, .. }
        ));
    }

    #[test]
    fn refuses_translations_implausible_for_the_declared_unit() {
        let quaternion = RotationConvention::Quaternion(QuaternionOrder::Xyzw);
        let millimetres_as_metres = "x,y,z,qx,qy,qz,qw\n412.5,-80.2,633.0,0,0,0,1\n";
        let error = parse_robot_poses(
            millimetres_as_metres,
            RobotPoseFormat::Csv,
            "p.csv",
            &RobotPoseOptions::new(LengthUnit::Metres, quaternion),
        )
        .expect_err("refused");
        assert!(
            error.to_string().contains("looks like millimetres"),
            "{error}"
        );
        let metres_as_millimetres = "x,y,z,qx,qy,qz,qw\n0.4125,-0.0802,0.633,0,0,0,1\n";
        let error = parse_robot_poses(
            metres_as_millimetres,
            RobotPoseFormat::Csv,
            "p.csv",
            &RobotPoseOptions::new(LengthUnit::Millimetres, quaternion),
        )
        .expect_err("refused");
        assert!(error.to_string().contains("looks like metres"), "{error}");
        let millimetres = parse_robot_poses(
            millimetres_as_metres,
            RobotPoseFormat::Csv,
            "p.csv",
            &RobotPoseOptions::new(LengthUnit::Millimetres, quaternion),
        )
        .expect("reads");
        assert!((millimetres[0].base_from_flange.translation.vector.x - 0.4125).abs() < 1e-12);
    }
}
