//! One robot pose from named values: the column vocabulary, the conversion
//! under the declared conventions, and the checks of every value.

use geometry::Pose;
use nalgebra::{Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::{LengthUnit, QuaternionOrder, RobotPose, RobotPoseOptions, RotationConvention};
use crate::hand_eye::averaging::nearest_rotation;
use crate::hand_eye::error::{Location, RobotPoseProblem};

/// A quaternion off unit length by more than this was not written as a
/// rotation (printing to 4 decimals keeps it within 2e-4).
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;
/// Largest element of `RᵀR − I` accepted in a rotation matrix (the same
/// rounding budget as a quaternion's length).
const ORTHONORMAL_TOLERANCE: f64 = 1e-3;
/// The last row of a homogeneous matrix is written exactly; only rounding is
/// forgiven.
const HOMOGENEOUS_TOLERANCE: f64 = 1e-6;
/// No robot flange is farther than this from its base origin (the largest
/// arms reach 4 m; 20 m leaves room for gantries and tracks).
const MAX_REACH_M: f64 = 20.0;

const FRAME: &str = "frame";
const TRANSLATION: [&str; 3] = ["x", "y", "z"];
const QUATERNION_XYZW: [&str; 4] = ["qx", "qy", "qz", "qw"];
const QUATERNION_WXYZ: [&str; 4] = ["qw", "qx", "qy", "qz"];
const AXIS_ANGLE: [&str; 3] = ["rx", "ry", "rz"];
const ROLL_PITCH_YAW: [&str; 3] = ["roll", "pitch", "yaw"];

/// A value as the file wrote it.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum RawValue {
    Number(f64),
    Text(String),
}

/// The named values of one pose, and where they are.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Record {
    pub location: Location,
    pub fields: Vec<(String, RawValue)>,
    /// Written as a nested 4×4 (or 3×4) matrix: a matrix whatever the
    /// declared convention, as nothing else has that shape.
    pub nested_matrix: bool,
}

/// A problem and where it is (the file is added by the caller).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Located {
    pub location: Location,
    pub problem: RobotPoseProblem,
}

impl Located {
    pub fn new(location: Location, problem: RobotPoseProblem) -> Located {
        Located { location, problem }
    }
}

/// `m{row}{column}`.
pub(super) fn matrix_name(index: usize) -> String {
    format!("m{}{}", index / 4, index % 4)
}

/// A column name in the canonical form: trimmed, lower case, unquoted.
pub(super) fn canonical_name(name: &str) -> String {
    name.trim().trim_matches('"').trim().to_ascii_lowercase()
}

fn is_known(name: &str) -> bool {
    let is_matrix = name.len() == 3
        && name.starts_with('m')
        && name[1..].chars().all(|c| ('0'..='3').contains(&c));
    name == FRAME
        || is_matrix
        || TRANSLATION.contains(&name)
        || QUATERNION_XYZW.contains(&name)
        || AXIS_ANGLE.contains(&name)
        || ROLL_PITCH_YAW.contains(&name)
}

/// The columns a convention needs.
fn required_columns(convention: RotationConvention) -> Vec<String> {
    let strings = |names: &[&str]| {
        names
            .iter()
            .map(|name| name.to_string())
            .collect::<Vec<_>>()
    };
    match convention {
        RotationConvention::Quaternion(_) => {
            strings(&[&TRANSLATION[..], &QUATERNION_XYZW[..]].concat())
        }
        RotationConvention::AxisAngle(_) => strings(&[TRANSLATION, AXIS_ANGLE].concat()),
        RotationConvention::RollPitchYaw(_) => strings(&[TRANSLATION, ROLL_PITCH_YAW].concat()),
        RotationConvention::Matrix => (0..12).map(matrix_name).collect(),
    }
}

/// The names of `count` unnamed numbers in the declared convention, or the
/// count expected and what it stands for.
pub(super) fn unnamed_columns(
    count: usize,
    convention: RotationConvention,
) -> Result<Vec<String>, RobotPoseProblem> {
    let strings = |names: &[&str]| {
        names
            .iter()
            .map(|name| name.to_string())
            .collect::<Vec<_>>()
    };
    let (expected, what) = match convention {
        RotationConvention::Matrix if count == 16 || count == 12 => {
            return Ok((0..count).map(matrix_name).collect());
        }
        RotationConvention::Matrix => (16, "a row-major 4×4 matrix, or its first 3 rows"),
        RotationConvention::Quaternion(order) if count == 7 => {
            let rotation = match order {
                QuaternionOrder::Xyzw => QUATERNION_XYZW,
                QuaternionOrder::Wxyz => QUATERNION_WXYZ,
            };
            return Ok(strings(&[&TRANSLATION[..], &rotation[..]].concat()));
        }
        RotationConvention::Quaternion(_) => (7, "x y z and the quaternion"),
        RotationConvention::AxisAngle(_) if count == 6 => {
            return Ok(strings(&[TRANSLATION, AXIS_ANGLE].concat()));
        }
        RotationConvention::RollPitchYaw(_) if count == 6 => {
            return Ok(strings(&[TRANSLATION, ROLL_PITCH_YAW].concat()));
        }
        RotationConvention::AxisAngle(_) | RotationConvention::RollPitchYaw(_) => {
            (6, "x y z and three angles")
        }
    };
    Err(RobotPoseProblem::WrongCount {
        found: count,
        expected,
        what: format!("{what}, as declared: {convention}"),
    })
}

/// Checks a set of column names: no duplicates, none unknown, all the
/// declared convention needs present. Columns of other conventions are
/// allowed and ignored: the declaration decides.
pub(super) fn check_columns(
    names: &[String],
    convention: RotationConvention,
) -> Result<(), RobotPoseProblem> {
    for (index, name) in names.iter().enumerate() {
        if names[..index].contains(name) {
            return Err(RobotPoseProblem::DuplicateColumn {
                column: name.clone(),
            });
        }
    }
    let unknown: Vec<String> = names
        .iter()
        .filter(|name| !is_known(name))
        .cloned()
        .collect();
    if !unknown.is_empty() {
        return Err(RobotPoseProblem::UnknownColumns { columns: unknown });
    }
    let mut missing: Vec<String> = required_columns(convention)
        .into_iter()
        .filter(|name| !names.contains(name))
        .collect();
    if convention == RotationConvention::Matrix {
        let bottom: Vec<String> = (12..16).map(matrix_name).collect();
        let present = bottom.iter().filter(|name| names.contains(name)).count();
        if present > 0 && present < 4 {
            missing.extend(bottom.into_iter().filter(|name| !names.contains(name)));
        }
    }
    if missing.is_empty() {
        Ok(())
    } else {
        Err(RobotPoseProblem::MissingColumns {
            columns: missing,
            convention: convention.to_string(),
        })
    }
}

/// The pose of one record, checked.
pub(super) fn pose_from_record(
    record: &Record,
    default_frame: String,
    options: &RobotPoseOptions,
) -> Result<RobotPose, Located> {
    let at = |problem| Located::new(record.location, problem);
    let convention = if record.nested_matrix {
        RotationConvention::Matrix
    } else {
        options.rotation
    };
    let names: Vec<String> = record.fields.iter().map(|(name, _)| name.clone()).collect();
    check_columns(&names, convention).map_err(at)?;
    let (translation, rotation) = translation_and_rotation(record, convention).map_err(at)?;
    let translation_m = translation * options.length_unit.metres_per_unit();
    check_reach(translation_m.norm(), options.length_unit).map_err(at)?;
    let frame = match record.fields.iter().find(|(name, _)| name == FRAME) {
        Some((_, RawValue::Text(text))) => text.trim().to_string(),
        Some((_, RawValue::Number(number))) if number.fract() == 0.0 => format!("{number:.0}"),
        Some((_, RawValue::Number(number))) => number.to_string(),
        None => default_frame,
    };
    Ok(RobotPose {
        frame,
        base_from_flange: Pose::from_parts(Translation3::from(translation_m), rotation),
    })
}

/// The translation (in the file's unit) and the rotation of a record.
fn translation_and_rotation(
    record: &Record,
    convention: RotationConvention,
) -> Result<(Vector3<f64>, UnitQuaternion<f64>), RobotPoseProblem> {
    let value = |name: &str| number(record, name);
    let translation = || -> Result<Vector3<f64>, RobotPoseProblem> {
        Ok(Vector3::new(value("x")?, value("y")?, value("z")?))
    };
    match convention {
        RotationConvention::Matrix => matrix_pose(record),
        RotationConvention::Quaternion(_) => {
            let q = Quaternion::new(value("qw")?, value("qx")?, value("qy")?, value("qz")?);
            if (q.norm() - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                return Err(RobotPoseProblem::NonUnitQuaternion {
                    norm: q.norm(),
                    tolerance: QUATERNION_NORM_TOLERANCE,
                });
            }
            Ok((translation()?, UnitQuaternion::from_quaternion(q)))
        }
        RotationConvention::AxisAngle(unit) => {
            let rotation_vector =
                Vector3::new(value("rx")?, value("ry")?, value("rz")?) * unit.radians_per_unit();
            Ok((
                translation()?,
                UnitQuaternion::from_scaled_axis(rotation_vector),
            ))
        }
        RotationConvention::RollPitchYaw(unit) => {
            let scale = unit.radians_per_unit();
            // nalgebra's Euler angles are ROS's: Rz(yaw) · Ry(pitch) · Rx(roll).
            let rotation = UnitQuaternion::from_euler_angles(
                value("roll")? * scale,
                value("pitch")? * scale,
                value("yaw")? * scale,
            );
            Ok((translation()?, rotation))
        }
    }
}

fn number(record: &Record, name: &str) -> Result<f64, RobotPoseProblem> {
    let Some((_, raw)) = record.fields.iter().find(|(field, _)| field == name) else {
        return Err(RobotPoseProblem::MissingColumns {
            columns: vec![name.to_string()],
            convention: "this entry".to_string(),
        });
    };
    let value = match raw {
        RawValue::Number(value) => *value,
        RawValue::Text(text) => {
            text.trim()
                .parse::<f64>()
                .map_err(|_| RobotPoseProblem::NotANumber {
                    column: name.to_string(),
                    text: text.clone(),
                })?
        }
    };
    if value.is_finite() {
        Ok(value)
    } else {
        Err(RobotPoseProblem::NotFinite {
            column: name.to_string(),
            value,
        })
    }
}

fn matrix_pose(record: &Record) -> Result<(Vector3<f64>, UnitQuaternion<f64>), RobotPoseProblem> {
    let element = |row: usize, column: usize| number(record, &matrix_name(4 * row + column));
    let mut rotation = Matrix3::zeros();
    for row in 0..3 {
        for column in 0..3 {
            rotation[(row, column)] = element(row, column)?;
        }
    }
    let translation = Vector3::new(element(0, 3)?, element(1, 3)?, element(2, 3)?);
    if record.fields.iter().any(|(name, _)| name == "m30") {
        let bottom = [
            element(3, 0)?,
            element(3, 1)?,
            element(3, 2)?,
            element(3, 3)? - 1.0,
        ];
        if bottom
            .iter()
            .any(|value| value.abs() > HOMOGENEOUS_TOLERANCE)
        {
            return Err(RobotPoseProblem::NotHomogeneous);
        }
    }
    let deviation = (rotation.transpose() * rotation - Matrix3::identity()).amax();
    if deviation > ORTHONORMAL_TOLERANCE {
        return Err(RobotPoseProblem::NotOrthonormal {
            deviation,
            tolerance: ORTHONORMAL_TOLERANCE,
        });
    }
    let determinant = rotation.determinant();
    if determinant < 0.0 {
        return Err(RobotPoseProblem::Reflection { determinant });
    }
    let Some(rotation) = nearest_rotation(&rotation) else {
        return Err(RobotPoseProblem::NotOrthonormal {
            deviation,
            tolerance: ORTHONORMAL_TOLERANCE,
        });
    };
    Ok((translation, rotation))
}

fn check_reach(distance_m: f64, unit: LengthUnit) -> Result<(), RobotPoseProblem> {
    if distance_m <= MAX_REACH_M {
        return Ok(());
    }
    let as_millimetres_m = distance_m * LengthUnit::Millimetres.metres_per_unit();
    let hint = if unit == LengthUnit::Metres && as_millimetres_m <= MAX_REACH_M {
        "the file looks like millimetres (declare LengthUnit::Millimetres)".to_string()
    } else {
        format!("no robot reaches farther than {MAX_REACH_M:.0} m")
    };
    Err(RobotPoseProblem::ImplausibleTranslation {
        distance: distance_m / unit.metres_per_unit(),
        unit,
        hint,
    })
}
