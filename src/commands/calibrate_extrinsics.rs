//! `benchvision calibrate extrinsics`: every camera's pose relative to a
//! reference camera, from synchronised videos or image folders of one
//! target; and the reading of that result for `track --extrinsics`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use calib::{
    calibrate_extrinsics, ExtrinsicsOptions, ExtrinsicsResult, ExtrinsicsView, SyncedFrame,
};
use charuco::{DetectorParams, MarkerPolarity, RigDetector};
use clap::{Args, ValueEnum};
use opencv::prelude::*;
use rig::{Rig, TargetSpec};
use serde::{Deserialize, Serialize};
use tracking::CameraRelations;

use super::register::{ResidualSummary, TransformRecord};
use super::track::{open_inputs, parse_input};
use crate::progress::frame_bar;

/// The `kind` of an extrinsics result.
const KIND: &str = "extrinsics";

#[derive(Args, Debug, Clone)]
pub struct ExtrinsicsArgs {
    /// The rig: its cameras' intrinsics and the target.
    #[arg(long)]
    pub rig: PathBuf,
    /// The target of the rig that every camera films.
    #[arg(long)]
    pub target: String,
    /// `CAMERA=PATH`: a folder of images or a video per camera, paired by
    /// frame index; repeat per camera.
    #[arg(long = "input", value_parser = parse_input, required = true)]
    pub inputs: Vec<(String, PathBuf)>,
    /// The camera every pose is relative to (default: the first input).
    #[arg(long)]
    pub reference: Option<String>,
    /// The calibration JSON to write.
    #[arg(long)]
    pub out: PathBuf,
    /// How the target's markers are printed.
    #[arg(long, value_enum, default_value = "black-on-white")]
    pub polarity: Polarity,
    /// Look at every N-th frame set.
    #[arg(long, default_value_t = 1)]
    pub every: u64,
}

/// How a target's markers are printed (shared by the calibrate commands).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Polarity {
    BlackOnWhite,
    WhiteOnBlack,
    Either,
}

impl From<Polarity> for MarkerPolarity {
    fn from(polarity: Polarity) -> MarkerPolarity {
        match polarity {
            Polarity::BlackOnWhite => MarkerPolarity::BlackOnWhite,
            Polarity::WhiteOnBlack => MarkerPolarity::WhiteOnBlack,
            Polarity::Either => MarkerPolarity::Either,
        }
    }
}

/// The contract's calibration JSON (section 4) for extrinsics.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ExtrinsicsFile {
    pub kind: String,
    /// The reference camera: the parent of every transform.
    pub reference: String,
    #[serde(default)]
    pub target: String,
    /// `reference_from_camera`, one per non-reference camera.
    pub transforms: Vec<TransformRecord>,
    /// Synchronised frames used.
    pub views_used: usize,
    pub views_rejected: Vec<RejectedRecord>,
    pub residual_px: ResidualSummary,
    #[serde(default)]
    pub cameras: Vec<CameraRecord>,
    #[serde(default)]
    pub shared_frames: Vec<SharedRecord>,
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RejectedRecord {
    pub view: String,
    pub reason: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CameraRecord {
    pub camera: String,
    pub frames: usize,
    pub points: usize,
    pub rms_px: f64,
    pub max_px: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SharedRecord {
    pub first: String,
    pub second: String,
    pub frames: usize,
}

pub fn run(args: &ExtrinsicsArgs) -> Result<ExtrinsicsResult> {
    let rig = Rig::load(&args.rig)?;
    let Some(target_index) = rig.targets.iter().position(|t| t.name == args.target) else {
        let known: Vec<&str> = rig.targets.iter().map(|t| t.name.as_str()).collect();
        bail!(
            "target {:?} is not in the rig (targets: {}): {}",
            args.target,
            known.join(", "),
            args.rig.display()
        );
    };
    let target = &rig.targets[target_index];
    let params = DetectorParams {
        polarity: args.polarity.into(),
        ..DetectorParams::default()
    };
    let mut cameras = Vec::new();
    let mut detectors = Vec::new();
    for (name, _) in &args.inputs {
        let Some(camera) = rig.camera(name) else {
            let known: Vec<&str> = rig.cameras.iter().map(|c| c.name.as_str()).collect();
            bail!(
                "input camera {name:?} is not in the rig (cameras: {}): {}",
                known.join(", "),
                args.rig.display()
            );
        };
        cameras.push((name.clone(), camera.intrinsics.camera_model()));
        detectors.push(
            RigDetector::new(&rig, name, params.clone())
                .with_context(|| format!("camera {name}"))?,
        );
    }
    if let Some(reference) = &args.reference {
        if !args.inputs.iter().any(|(name, _)| name == reference) {
            bail!("--reference {reference:?} is not one of the --input cameras");
        }
    }

    let frames = synced_frames(args, &rig, target_index, target, &detectors)?;
    let options = ExtrinsicsOptions {
        reference: args.reference.clone(),
        solver: params.solver,
        ..ExtrinsicsOptions::default()
    };
    let result = calibrate_extrinsics(&frames, &cameras, &options)
        .with_context(|| format!("extrinsics from {} frame sets", frames.len()))?;
    let file = result_file(&result, &args.target);
    let text = serde_json::to_string_pretty(&file)?;
    std::fs::write(&args.out, text + "\n")
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    print_summary(&result, &args.out);
    Ok(result)
}

/// Every frame set's views of the target: the ChArUco corners of a board,
/// the refined marker corners of a marker target.
fn synced_frames(
    args: &ExtrinsicsArgs,
    rig: &Rig,
    target_index: usize,
    target: &TargetSpec,
    detectors: &[RigDetector],
) -> Result<Vec<SyncedFrame>> {
    let mut inputs = open_inputs(&args.inputs, None)?;
    let bar = frame_bar(inputs.len_hint());
    let mut frames = Vec::new();
    let every = args.every.max(1);
    for set in inputs.by_ref() {
        bar.inc(1);
        if set.index % every != 0 {
            continue;
        }
        let mut views = Vec::new();
        for (camera, frame) in set.frames {
            let frame = match frame {
                Ok(frame) => frame,
                Err(error) => {
                    bar.suspend(|| {
                        eprintln!(
                            "warning: frame {} of camera {camera}: skipped: {error}",
                            set.index
                        )
                    });
                    continue;
                }
            };
            let Some(index) = args.inputs.iter().position(|(name, _)| *name == camera) else {
                continue;
            };
            if let Some(spec) = rig.camera(&camera) {
                let (width, height) = (frame.image.cols() as u32, frame.image.rows() as u32);
                let intrinsics = &spec.intrinsics;
                if (intrinsics.image_width, intrinsics.image_height) != (width, height) {
                    bail!(
                        "camera {camera}: frame {} is {width}×{height}, its intrinsics are for {}×{}: {}",
                        set.index,
                        intrinsics.image_width,
                        intrinsics.image_height,
                        spec.intrinsics_path.display()
                    );
                }
            }
            let detections = match detectors[index].detect(&frame.image) {
                Ok(detections) => detections,
                Err(error) => {
                    bar.suspend(|| {
                        eprintln!("warning: frame {} of camera {camera}: {error}", set.index)
                    });
                    continue;
                }
            };
            let points = detections.target_points(target_index, target);
            if !points.is_empty() {
                views.push(ExtrinsicsView { camera, points });
            }
        }
        frames.push(SyncedFrame {
            name: format!("frame {}", set.index),
            views,
        });
    }
    bar.finish_and_clear();
    Ok(frames)
}

fn result_file(result: &ExtrinsicsResult, target: &str) -> ExtrinsicsFile {
    ExtrinsicsFile {
        kind: KIND.into(),
        reference: result.reference.clone(),
        target: target.into(),
        transforms: result
            .cameras
            .iter()
            .filter(|camera| camera.camera != result.reference)
            .map(|camera| {
                let record = rig::PoseRecord::new(
                    &result.reference,
                    &camera.camera,
                    &camera.reference_from_camera,
                    Vec::new(),
                    camera.rms_px,
                );
                TransformRecord {
                    parent: record.parent,
                    child: record.child,
                    translation: record.translation,
                    rotation: record.rotation,
                    covariance: record.covariance,
                }
            })
            .collect(),
        views_used: result.frames.len(),
        views_rejected: result
            .rejected
            .iter()
            .map(|view| RejectedRecord {
                view: format!("{} {}", view.frame, view.camera),
                reason: view.reason.clone(),
            })
            .collect(),
        residual_px: ResidualSummary {
            rms: result.rms_px,
            max: result.max_px,
        },
        cameras: result
            .cameras
            .iter()
            .map(|camera| CameraRecord {
                camera: camera.camera.clone(),
                frames: camera.frames,
                points: camera.points,
                rms_px: camera.rms_px,
                max_px: camera.max_px,
            })
            .collect(),
        shared_frames: result
            .shared_frames
            .iter()
            .map(|pair| SharedRecord {
                first: pair.first.clone(),
                second: pair.second.clone(),
                frames: pair.frames,
            })
            .collect(),
        warnings: result.warnings.clone(),
    }
}

fn print_summary(result: &ExtrinsicsResult, out: &Path) {
    println!(
        "extrinsics relative to {}: {} frames used ({} seen by one camera only), {} views rejected, RMS {:.3} px, max {:.3} px",
        result.reference,
        result.frames.len(),
        result.unshared_frames,
        result.rejected.len(),
        result.rms_px,
        result.max_px
    );
    for camera in &result.cameras {
        let t = camera.reference_from_camera.pose.translation.vector;
        let (sigma_t, sigma_r) = camera.reference_from_camera.sigmas();
        println!(
            "  {:<12} t = [{:+.4}, {:+.4}, {:+.4}] m  σ = {:.2} mm / {:.3}°  RMS {:.3} px over {} frames",
            camera.camera,
            t.x,
            t.y,
            t.z,
            1e3 * sigma_t,
            sigma_r.to_degrees(),
            camera.rms_px,
            camera.frames
        );
    }
    for pair in &result.shared_frames {
        println!("  {}–{}: {} frames", pair.first, pair.second, pair.frames);
    }
    for warning in &result.warnings {
        eprintln!("warning: {warning}");
    }
    println!("written: {}", out.display());
}

/// The camera relations of an extrinsics result, for the tracker: every
/// `reference_from_camera`, and each pair of non-reference cameras composed
/// through the reference (their errors taken as independent).
pub fn load_relations(path: &Path, rig: &Rig) -> Result<CameraRelations> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let file: ExtrinsicsFile = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not an extrinsics result (expected {{\"kind\": \"extrinsics\", \"reference\", \"transforms\": [...]}})",
            path.display()
        )
    })?;
    if file.kind != KIND {
        bail!(
            "{} is a {:?} calibration, not {KIND:?}",
            path.display(),
            file.kind
        );
    }
    let mut placed = Vec::new();
    for transform in &file.transforms {
        for name in [&transform.parent, &transform.child] {
            if rig.camera(name).is_none() {
                bail!(
                    "camera {name:?} of {} is not in the rig {}",
                    path.display(),
                    rig.path.display()
                );
            }
        }
        if transform.parent != file.reference {
            bail!(
                "{}: transform {}_from_{} is not relative to the reference camera {}",
                path.display(),
                transform.parent,
                transform.child,
                file.reference
            );
        }
        let record = rig::PoseRecord {
            parent: transform.parent.clone(),
            child: transform.child.clone(),
            translation: transform.translation,
            rotation: transform.rotation,
            covariance: transform.covariance.clone(),
            cameras: Vec::new(),
            residual_px: 0.0,
            fused_cameras: Vec::new(),
        };
        let Some(estimate) = record.estimate() else {
            bail!(
                "{}: transform {}_from_{} has a zero quaternion or not 36 covariance numbers",
                path.display(),
                transform.parent,
                transform.child
            );
        };
        placed.push((transform.child.clone(), estimate));
    }
    let mut relations = CameraRelations::default();
    for (index, (camera, reference_from_camera)) in placed.iter().enumerate() {
        relations.insert_known(&file.reference, camera, reference_from_camera);
        for (other, reference_from_other) in &placed[index + 1..] {
            let camera_from_other = reference_from_camera
                .inverse()
                .compose(reference_from_other);
            relations.insert_known(camera, other, &camera_from_other);
        }
    }
    Ok(relations)
}
