//! `benchvision register`: the transform between two frames from three or
//! more features located in both, written as the contract's calibration
//! result (`"kind": "registration"`).
//!
//! Input: a CSV with a header, one feature a row. Columns
//! `name,from_x,from_y,from_z,to_x,to_y,to_z` in metres; with `--pixels`
//! the from side is a camera's pixel and depth instead,
//! `name,u,v,depth,to_x,to_y,to_z` (raw distorted pixels, depth along the
//! optical axis in metres), deprojected with `--intrinsics`. Other columns
//! are ignored.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use calib::{deproject, register, Registration, RegistrationOptions, ScaleMode};
use clap::Args;
use nalgebra::{Point2, Point3};
use rig::Intrinsics;
use serde::{Deserialize, Serialize};

#[derive(Args, Debug, Clone)]
pub struct RegisterArgs {
    /// CSV of corresponding features (see the module documentation).
    #[arg(long)]
    pub points: PathBuf,
    /// Name of the frame the `from_*` (or pixel) columns are in: the child
    /// of the result.
    #[arg(long)]
    pub from: String,
    /// Name of the frame the `to_*` columns are in: the parent of the result.
    #[arg(long)]
    pub to: String,
    /// Where to write the result JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// The from side is `u,v,depth` of a camera (raw pixels, metres).
    #[arg(long, requires = "intrinsics")]
    pub pixels: bool,
    /// The camera's intrinsics (OpenCV FileStorage or ROS camera_info YAML),
    /// for `--pixels`.
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// Declared standard deviation per axis of one feature's residual (both
    /// measurements together), mm: the covariance never claims better.
    #[arg(long, default_value_t = 1e3 * RegistrationOptions::default().measurement_sigma_m)]
    pub sigma_mm: f64,
    /// Estimate a scale between the two frames too (a similarity).
    #[arg(long)]
    pub with_scale: bool,
    /// Refuse the result when a feature's residual exceeds this, mm
    /// (default: 10 times --sigma-mm).
    #[arg(long)]
    pub max_residual_mm: Option<f64>,
}

/// The contract's calibration result (section 4) for a registration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegistrationResult {
    pub kind: String,
    pub transforms: Vec<TransformRecord>,
    /// The scale `s` of `parent = s · R · child + t`, when estimated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<ScaleRecord>,
    pub points_used: usize,
    pub residual_m: ResidualSummary,
    /// Standard deviations per axis of one residual, metres.
    pub sigma_m: SigmaRecord,
    pub points: Vec<PointRecord>,
    pub warnings: Vec<String>,
}

/// A `parent_from_child` pose of section 2, without the tracking fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformRecord {
    pub parent: String,
    pub child: String,
    /// Metres.
    pub translation: [f64; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
    /// 6×6 row-major, (x, y, z, rot_x, rot_y, rot_z), m² and rad².
    pub covariance: Vec<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScaleRecord {
    pub value: f64,
    pub sigma: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResidualSummary {
    pub rms: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SigmaRecord {
    /// `--sigma-mm`, in metres.
    pub declared: f64,
    /// From the residual scatter.
    pub scatter: f64,
    /// The larger of the two: what the covariance uses.
    pub used: f64,
}

/// One feature's residual `to − T·from`, metres in the parent frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointRecord {
    pub name: String,
    pub residual: [f64; 3],
    pub residual_m: f64,
}

/// One feature read from the CSV.
struct Feature {
    name: String,
    in_from: Point3<f64>,
    in_to: Point3<f64>,
}

pub fn run(args: &RegisterArgs) -> Result<()> {
    let sigma_m = 1e-3 * args.sigma_mm;
    let options = RegistrationOptions {
        scale: if args.with_scale {
            ScaleMode::Estimated
        } else {
            ScaleMode::Fixed
        },
        measurement_sigma_m: sigma_m,
    };
    let camera = match (&args.intrinsics, args.pixels) {
        (Some(path), true) => Some(Intrinsics::load(path)?.camera_model()),
        (Some(_), false) => bail!("--intrinsics is only used with --pixels"),
        (None, _) => None,
    };
    let features = read_features(&args.points, camera.as_ref())?;
    let from: Vec<Point3<f64>> = features.iter().map(|f| f.in_from).collect();
    let to: Vec<Point3<f64>> = features.iter().map(|f| f.in_to).collect();
    let registration = register(&from, &to, &options)
        .with_context(|| format!("registering the features of {}", args.points.display()))?;

    let max_residual_m = args.max_residual_mm.map_or(10.0 * sigma_m, |mm| 1e-3 * mm);
    if registration.max_m > max_residual_m {
        let worst = registration
            .residuals
            .iter()
            .max_by(|a, b| a.residual_m.total_cmp(&b.residual_m))
            .map_or("?", |r| features[r.index].name.as_str());
        bail!(
            "feature {worst:?} is {:.2} mm from where the others put it (more than {:.2} mm): \
             its two positions do not correspond, or --sigma-mm is too small; no result written: {}",
            1e3 * registration.max_m,
            1e3 * max_residual_m,
            args.points.display()
        );
    }
    let result = result_record(args, &features, &registration);
    for warning in &result.warnings {
        eprintln!("warning: {warning}");
    }
    let text = serde_json::to_string_pretty(&result)?;
    std::fs::write(&args.out, text + "\n")
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    let (translation_sigma, rotation_sigma) = registration.to_from_from.sigmas();
    println!(
        "{}_from_{} from {} features: RMS residual {:.3} mm, max {:.3} mm, sigma {:.3} mm / {:.4} deg",
        args.to,
        args.from,
        features.len(),
        1e3 * registration.rms_m,
        1e3 * registration.max_m,
        1e3 * translation_sigma,
        rotation_sigma.to_degrees()
    );
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn result_record(
    args: &RegisterArgs,
    features: &[Feature],
    registration: &Registration,
) -> RegistrationResult {
    let estimate = &registration.to_from_from;
    let t = estimate.pose.translation.vector;
    let covariance = estimate.covariance;
    let name_of = |index: usize| features[index].name.clone();
    RegistrationResult {
        kind: "registration".into(),
        transforms: vec![TransformRecord {
            parent: args.to.clone(),
            child: args.from.clone(),
            translation: [t.x, t.y, t.z],
            rotation: geometry::quaternion_xyzw(&estimate.pose.rotation),
            covariance: (0..36).map(|i| covariance[(i / 6, i % 6)]).collect(),
        }],
        scale: args.with_scale.then_some(ScaleRecord {
            value: registration.scale,
            sigma: registration.scale_sigma,
        }),
        points_used: features.len(),
        residual_m: ResidualSummary {
            rms: registration.rms_m,
            max: registration.max_m,
        },
        sigma_m: SigmaRecord {
            declared: 1e-3 * args.sigma_mm,
            scatter: registration.scatter_sigma_m,
            used: registration.sigma_m,
        },
        points: registration
            .residuals
            .iter()
            .map(|r| PointRecord {
                name: name_of(r.index),
                residual: [r.residual_in_to.x, r.residual_in_to.y, r.residual_in_to.z],
                residual_m: r.residual_m,
            })
            .collect(),
        warnings: registration
            .warnings
            .iter()
            .map(|w| {
                // Name the feature rather than its index.
                let text = w.to_string();
                match w {
                    calib::RegistrationWarning::LargeResidual { index, .. } => text.replacen(
                        &format!("point {index}"),
                        &format!("feature {:?}", name_of(*index)),
                        1,
                    ),
                    _ => text,
                }
            })
            .collect(),
    }
}

/// The features of a points CSV, the from side deprojected when `camera`
/// is given. Errors name the file and line.
fn read_features(path: &Path, camera: Option<&geometry::CameraModel>) -> Result<Vec<Feature>> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let header = reader
        .headers()
        .with_context(|| format!("cannot read the header of {}", path.display()))?
        .clone();
    let from_columns: &[&str] = if camera.is_some() {
        &["u", "v", "depth"]
    } else {
        &["from_x", "from_y", "from_z"]
    };
    let column = |name: &str| -> Result<usize> {
        header.iter().position(|h| h == name).with_context(|| {
            format!(
                "{}: the header has no column {name:?} (it has: {}; expected name,{},to_x,to_y,to_z)",
                path.display(),
                header.iter().collect::<Vec<_>>().join(","),
                from_columns.join(",")
            )
        })
    };
    let name_column = column("name")?;
    let from_index = from_columns
        .iter()
        .map(|c| column(c))
        .collect::<Result<Vec<_>>>()?;
    let to_index = ["to_x", "to_y", "to_z"]
        .iter()
        .map(|c| column(c))
        .collect::<Result<Vec<_>>>()?;
    let mut features: Vec<Feature> = Vec::new();
    for record in reader.records() {
        let record = record.with_context(|| format!("cannot read {}", path.display()))?;
        let line = record.position().map_or(0, |p| p.line());
        let at = || format!("{} line {line}", path.display());
        let number =
            |index: usize| super::csv_fields::finite_number(&record, &header, index, &at());
        let name = record.get(name_column).unwrap_or("").to_string();
        if name.is_empty() {
            bail!("{}: the feature has no name", at());
        }
        if features.iter().any(|f| f.name == name) {
            bail!("{}: feature {name:?} appears twice", at());
        }
        let from = [
            number(from_index[0])?,
            number(from_index[1])?,
            number(from_index[2])?,
        ];
        let in_from = match camera {
            Some(camera) => deproject(camera, &Point2::new(from[0], from[1]), from[2])
                .with_context(|| format!("{}: feature {name:?}", at()))?,
            None => Point3::from(from),
        };
        let in_to = Point3::new(
            number(to_index[0])?,
            number(to_index[1])?,
            number(to_index[2])?,
        );
        features.push(Feature {
            name,
            in_from,
            in_to,
        });
    }
    Ok(features)
}
