//! `benchvision retarget`: a taught trajectory moved between the robot's
//! frame and a board's frame with a calibration result (`register` or
//! hand-eye JSON).
//!
//! The trajectory CSV has a header with at least `t,x,y,z,qx,qy,qz,qw`: at
//! time `t` the pose `frame_from_tool` (metres, unit quaternion `[x, y, z,
//! w]`). Each row becomes `other_from_tool = other_from_frame ·
//! frame_from_tool`; every other column, and the column order, is passed
//! through unchanged. Quaternions keep their sign from row to row (no
//! re-normalisation to `w ≥ 0`), so a continuous trajectory stays
//! continuous.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use geometry::Pose;
use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};
use serde::Deserialize;

use super::register::{ScaleRecord, TransformRecord};

/// The contract's name of the robot base frame (interface section 4).
const ROBOT_BASE_FRAME: &str = "base";
/// A quaternion whose norm is this far from 1 is refused rather than
/// normalised: it is not a rotation written with too few digits.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Direction {
    /// The trajectory is in the robot's frame; write it in the board's.
    RobotToBoard,
    /// The trajectory is in the board's frame; write it in the robot's.
    BoardToRobot,
}

#[derive(Args, Debug, Clone)]
pub struct RetargetArgs {
    /// The taught trajectory CSV (header required).
    #[arg(long)]
    pub trajectory: PathBuf,
    /// A calibration result JSON (`benchvision register`, or hand-eye)
    /// holding the transform between the robot and the board.
    #[arg(long)]
    pub transform: PathBuf,
    /// Which way to move the trajectory.
    #[arg(long, value_enum)]
    pub direction: Direction,
    /// The robot's frame in the result (default: `base`, the contract's
    /// robot base, when the result has it).
    #[arg(long)]
    pub robot: Option<String>,
    /// The board's frame in the result (default: the other end of the one
    /// transform that has the robot's frame).
    #[arg(long)]
    pub board: Option<String>,
    /// Where to write the moved trajectory.
    #[arg(long)]
    pub out: PathBuf,
}

/// The parts of a calibration result that retargeting needs.
#[derive(Debug, Deserialize)]
struct CalibrationResult {
    transforms: Vec<TransformRecord>,
    #[serde(default)]
    scale: Option<ScaleRecord>,
}

/// `parent = scale · rotation · child + translation`.
#[derive(Debug, Clone, Copy)]
struct Similarity {
    pose: Pose,
    scale: f64,
}

impl Similarity {
    fn apply(&self, tool: &Pose) -> Pose {
        let position = self.pose * Point3::from(tool.translation.vector * self.scale);
        Pose::from_parts(
            Translation3::from(position.coords),
            self.pose.rotation * tool.rotation,
        )
    }

    fn inverse(&self) -> Similarity {
        let inverse = self.pose.inverse();
        Similarity {
            pose: Pose::from_parts(
                Translation3::from(inverse.translation.vector / self.scale),
                inverse.rotation,
            ),
            scale: 1.0 / self.scale,
        }
    }
}

pub fn run(args: &RetargetArgs) -> Result<()> {
    let (robot_from_board, robot, board) = robot_from_board(args)?;
    let map = match args.direction {
        Direction::RobotToBoard => robot_from_board.inverse(),
        Direction::BoardToRobot => robot_from_board,
    };
    let rows = retarget_file(&args.trajectory, &args.out, &map)?;
    let (source, target) = match args.direction {
        Direction::RobotToBoard => (&robot, &board),
        Direction::BoardToRobot => (&board, &robot),
    };
    println!(
        "{rows} poses moved from {source:?} to {target:?}: {}",
        args.out.display()
    );
    Ok(())
}

/// The transform `robot_from_board` of the result, and the two frame names.
fn robot_from_board(args: &RetargetArgs) -> Result<(Similarity, String, String)> {
    let path = &args.transform;
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let result: CalibrationResult = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not a calibration result (expected {{\"transforms\": [{{\"parent\", \"child\", \"translation\", \"rotation\", ...}}]}})",
            path.display()
        )
    })?;
    let links =
        |transform: &TransformRecord| format!("{}_from_{}", transform.parent, transform.child);
    let all = result
        .transforms
        .iter()
        .map(links)
        .collect::<Vec<_>>()
        .join(", ");
    let robot = match &args.robot {
        Some(robot) => robot.clone(),
        None if result
            .transforms
            .iter()
            .any(|t| t.parent == ROBOT_BASE_FRAME || t.child == ROBOT_BASE_FRAME) =>
        {
            ROBOT_BASE_FRAME.to_string()
        }
        None => bail!(
            "cannot tell which frame of {} is the robot's (transforms: {all}): name it with --robot",
            path.display()
        ),
    };
    let candidates: Vec<&TransformRecord> = result
        .transforms
        .iter()
        .filter(|t| {
            let other = if t.parent == robot {
                &t.child
            } else if t.child == robot {
                &t.parent
            } else {
                return false;
            };
            args.board.as_ref().is_none_or(|board| board == other)
        })
        .collect();
    let transform = match candidates.as_slice() {
        [only] => *only,
        [] => bail!(
            "{} has no transform between {robot:?} and {} (transforms: {all})",
            path.display(),
            args.board
                .as_ref()
                .map_or("another frame".to_string(), |b| format!("{b:?}"))
        ),
        _ => bail!(
            "{} has several transforms with {robot:?} (transforms: {all}): name the board's frame with --board",
            path.display()
        ),
    };
    let Some(rotation) = geometry::unit_quaternion_from_xyzw(transform.rotation) else {
        bail!(
            "{}: transform {} has a zero rotation quaternion",
            path.display(),
            links(transform)
        );
    };
    if !transform.translation.iter().all(|v| v.is_finite()) {
        bail!(
            "{}: transform {} has a non-finite translation",
            path.display(),
            links(transform)
        );
    }
    let scale = result.scale.map_or(1.0, |s| s.value);
    if !(scale.is_finite() && scale > 0.0) {
        bail!("{}: scale {scale} is not a positive number", path.display());
    }
    let [x, y, z] = transform.translation;
    let parent_from_child = Similarity {
        pose: Pose::from_parts(Translation3::new(x, y, z), rotation),
        scale,
    };
    if transform.parent == robot {
        Ok((parent_from_child, robot, transform.child.clone()))
    } else {
        Ok((parent_from_child.inverse(), robot, transform.parent.clone()))
    }
}

/// Moves every row of `input` by `map`, writing `output`; the number of rows.
fn retarget_file(input: &Path, output: &Path, map: &Similarity) -> Result<usize> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(input)
        .with_context(|| format!("cannot read {}", input.display()))?;
    let header = reader
        .headers()
        .with_context(|| format!("cannot read the header of {}", input.display()))?
        .clone();
    let column = |name: &str| -> Result<usize> {
        header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{}: the header has no column {name:?} (it has: {}; needed: t,x,y,z,qx,qy,qz,qw)",
                input.display(),
                header.iter().collect::<Vec<_>>().join(",")
            )
        })
    };
    let columns = ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]
        .map(column)
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
    let mut writer = csv::Writer::from_path(output)
        .with_context(|| format!("cannot write {}", output.display()))?;
    writer
        .write_record(&header)
        .with_context(|| format!("cannot write {}", output.display()))?;
    let mut rows = 0;
    for record in reader.records() {
        let record = record.with_context(|| format!("cannot read {}", input.display()))?;
        let line = record.position().map_or(0, |p| p.line());
        let at = || format!("{} line {line}", input.display());
        let number =
            |index: usize| super::csv_fields::finite_number(&record, &header, index, &at());
        number(columns[0])?;
        let [x, y, z, qx, qy, qz, qw] = [
            number(columns[1])?,
            number(columns[2])?,
            number(columns[3])?,
            number(columns[4])?,
            number(columns[5])?,
            number(columns[6])?,
            number(columns[7])?,
        ];
        let quaternion = Quaternion::new(qw, qx, qy, qz);
        let norm = quaternion.norm();
        if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            bail!(
                "{}: quaternion ({qx}, {qy}, {qz}, {qw}) has norm {norm:.6}, not a unit quaternion",
                at()
            );
        }
        let frame_from_tool = Pose::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_quaternion(quaternion),
        );
        let other_from_tool = map.apply(&frame_from_tool);
        let t = other_from_tool.translation.vector;
        let q = other_from_tool.rotation.quaternion();
        let mut fields: Vec<String> = record.iter().map(str::to_string).collect();
        for (index, value) in columns[1..].iter().zip([t.x, t.y, t.z, q.i, q.j, q.k, q.w]) {
            fields[*index] = value.to_string();
        }
        writer
            .write_record(&fields)
            .with_context(|| format!("cannot write {}", output.display()))?;
        rows += 1;
    }
    writer
        .flush()
        .with_context(|| format!("cannot write {}", output.display()))?;
    Ok(rows)
}
