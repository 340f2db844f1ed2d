//! Camera-to-camera extrinsics from synchronised views of one target.
//!
//! Every camera of a rigid rig films the same target (a ChArUco board, a
//! marker square) in frames taken at the same instant. Each camera's pose
//! relative to a reference camera is initialised from per-frame PnP with a
//! robust average over the frames, then refined jointly with every frame's
//! target pose by a bundle adjustment (Levenberg–Marquardt, Huber loss)
//! that minimises the reprojection error of every corner in every camera.
//!
//! # Conventions
//! - The solved poses are `reference_from_camera` (parent = the reference
//!   camera, child = the camera), the reference fixed at the identity.
//! - Covariances follow the `geometry` crate: order (x, y, z, rot_x, rot_y,
//!   rot_z), errors about the reference camera's axes; each is the marginal
//!   block of σ̂² (JᵀWJ)⁻¹ of the whole adjustment, σ̂² from the residuals.
//! - Pixels are raw distorted pixels of each camera's model.

mod bundle;
mod initial;

use std::collections::BTreeMap;

use charuco::PointObservation;

use geometry::{CameraModel, Pose, PoseWithCovariance};

use crate::CalibError;

/// Fewest frames two cameras must share before their relation is trusted.
pub const MIN_SHARED_FRAMES: usize = 3;
/// A corner residual beyond this many pixels is down-weighted (Huber): about
/// three times the corner noise of a sharp image.
const DEFAULT_HUBER_PX: f64 = 1.0;
/// A view whose RMS residual exceeds this many times the median view RMS
/// (and [`MIN_OUTLIER_VIEW_PX`]) is an outlier: a wrong corner, motion blur,
/// a frame that was not taken at the same instant.
const OUTLIER_VIEW_FACTOR: f64 = 4.0;
/// A view is never an outlier below this RMS residual, px.
const MIN_OUTLIER_VIEW_PX: f64 = 1.0;
/// Rounds of rejecting outlier views and adjusting again.
const MAX_REJECTION_ROUNDS: usize = 4;

/// One camera's view of the target in one synchronised frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtrinsicsView {
    /// The camera's name, one of the `cameras` given to [`calibrate_extrinsics`].
    pub camera: String,
    /// The target's points (target frame) and where this camera saw them.
    pub points: Vec<PointObservation>,
}

/// All cameras' views of the target at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncedFrame {
    /// How reports name the frame (e.g. `frame 12`).
    pub name: String,
    pub views: Vec<ExtrinsicsView>,
}

/// Tuning of [`calibrate_extrinsics`].
#[derive(Debug, Clone)]
pub struct ExtrinsicsOptions {
    /// The camera every pose is relative to (default: the first camera).
    pub reference: Option<String>,
    /// Huber threshold of a corner's reprojection error, px.
    pub huber_px: f64,
    /// Fewest frames each camera must share with the cameras it is placed by.
    pub min_shared_frames: usize,
    /// The per-frame pose solver (fewest points of a view, σ floor).
    pub solver: charuco::PoseSolverParams,
}

impl Default for ExtrinsicsOptions {
    fn default() -> Self {
        ExtrinsicsOptions {
            reference: None,
            huber_px: DEFAULT_HUBER_PX,
            min_shared_frames: MIN_SHARED_FRAMES,
            solver: charuco::PoseSolverParams::default(),
        }
    }
}

/// One camera's solved pose and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraExtrinsics {
    pub camera: String,
    /// `reference_from_camera` (the identity, exactly, for the reference).
    pub reference_from_camera: PoseWithCovariance,
    /// Frames in which this camera's view was used.
    pub frames: usize,
    /// Corners of this camera used.
    pub points: usize,
    /// RMS and largest reprojection error of its corners, px.
    pub rms_px: f64,
    pub max_px: f64,
}

/// Frames used in which both cameras saw the target.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SharedFrames {
    pub first: String,
    pub second: String,
    pub frames: usize,
}

/// A view left out, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct RejectedView {
    pub frame: String,
    pub camera: String,
    pub reason: String,
}

/// The target's solved pose in one used frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTarget {
    pub frame: String,
    pub reference_from_target: Pose,
}

/// The result of [`calibrate_extrinsics`].
#[derive(Debug, Clone, PartialEq)]
pub struct ExtrinsicsResult {
    /// The reference camera's name.
    pub reference: String,
    /// Every camera, in the order given, the reference among them.
    pub cameras: Vec<CameraExtrinsics>,
    /// Every camera pair that shares a used frame, by name order of input.
    pub shared_frames: Vec<SharedFrames>,
    /// The frames used (seen by at least two cameras, after rejection).
    pub frames: Vec<FrameTarget>,
    /// Views left out: no pose from PnP, or outliers of the adjustment.
    pub rejected: Vec<RejectedView>,
    /// Frames in which fewer than two cameras saw the target.
    pub unshared_frames: usize,
    /// RMS and largest reprojection error of all corners used, px.
    pub rms_px: f64,
    pub max_px: f64,
    /// The residual σ̂ per coordinate behind the covariances, px.
    pub sigma_px: f64,
    /// Levenberg–Marquardt iterations of the last adjustment.
    pub iterations: usize,
    pub warnings: Vec<String>,
}

impl ExtrinsicsResult {
    /// The solved pose of a camera, by name.
    pub fn camera(&self, name: &str) -> Option<&CameraExtrinsics> {
        self.cameras.iter().find(|camera| camera.camera == name)
    }
}

/// Solves every camera's `reference_from_camera` from synchronised views of
/// one target.
///
/// `cameras` names every camera with its model; `frames` holds, per instant,
/// each camera's points of the target. Fails when a camera never shares a
/// frame with the reference's cameras ([`CalibError::CameraNotConnected`]),
/// shares fewer than `min_shared_frames` ([`CalibError::TooFewSharedFrames`]),
/// or the adjustment has no solution.
pub fn calibrate_extrinsics(
    frames: &[SyncedFrame],
    cameras: &[(String, CameraModel)],
    options: &ExtrinsicsOptions,
) -> Result<ExtrinsicsResult, CalibError> {
    validate(frames, cameras, options)?;
    let reference = match &options.reference {
        Some(name) => cameras
            .iter()
            .position(|(camera, _)| camera == name)
            .ok_or_else(|| CalibError::InvalidOption {
                what: "reference camera".into(),
                reason: format!("{name:?} is not one of the cameras"),
            })?,
        None => 0,
    };
    let models: Vec<CameraModel> = cameras.iter().map(|(_, model)| *model).collect();
    let names: Vec<&str> = cameras.iter().map(|(name, _)| name.as_str()).collect();

    let initial::Solved {
        frames: mut solved,
        mut rejected,
        unshared_frames,
    } = initial::solve_views(frames, &names, &models, &options.solver);
    let reference_from_camera =
        initial::initial_cameras(&solved, &names, reference, options.min_shared_frames)?;

    let mut warnings = Vec::new();
    let mut previous = None;
    let mut round = 0;
    let solution = loop {
        let (cameras_now, targets_now) = match &previous {
            Some(solution) => continuation(solution, &solved),
            None => (
                reference_from_camera.clone(),
                initial::initial_targets(&solved, &reference_from_camera),
            ),
        };
        let solution = bundle::adjust(
            &bundle::Problem {
                models: &models,
                reference,
                frames: &solved,
                huber_px: options.huber_px,
            },
            cameras_now,
            targets_now,
        )?;
        round += 1;
        let outliers = outlier_views(&solution);
        if outliers.is_empty() || round > MAX_REJECTION_ROUNDS {
            if !outliers.is_empty() {
                warnings.push(format!(
                    "{} views still look like outliers after {MAX_REJECTION_ROUNDS} rounds of rejection",
                    outliers.len()
                ));
            }
            break solution;
        }
        let cameras_now: Vec<Pose> = solution
            .reference_from_camera
            .iter()
            .map(|estimate| estimate.pose)
            .collect();
        for &(frame, _, worst_rms) in outliers.iter().rev() {
            let target = solution.reference_from_target[frame];
            for (view, reason) in outlier_in_frame(
                &solved[frame],
                &models,
                &cameras_now,
                target,
                worst_rms,
                options.huber_px,
            ) {
                let removed = solved[frame].views.remove(view);
                rejected.push(RejectedView {
                    frame: solved[frame].name.clone(),
                    camera: names[removed.camera].to_string(),
                    reason,
                });
            }
        }
        // Keep the solution's target poses aligned with the frames kept.
        let mut kept_targets = Vec::new();
        let mut kept_frames = Vec::new();
        for (frame, target) in solved.drain(..).zip(&solution.reference_from_target) {
            if frame.views.len() >= 2
                && frame
                    .views
                    .iter()
                    .any(|view| view.camera_from_target.is_some())
            {
                kept_frames.push(frame);
                kept_targets.push(*target);
            } else {
                for view in &frame.views {
                    rejected.push(RejectedView {
                        frame: frame.name.clone(),
                        camera: names[view.camera].to_string(),
                        reason: "the frame's other views were rejected".into(),
                    });
                }
            }
        }
        solved = kept_frames;
        // Connectivity may have changed with the views removed.
        initial::check_connected(&solved, &names, reference, options.min_shared_frames)?;
        previous = Some(bundle::Solution {
            reference_from_target: kept_targets,
            ..solution
        });
    };

    Ok(report(
        &solution,
        &solved,
        &names,
        reference,
        rejected,
        unshared_frames,
        warnings,
    ))
}

/// How well one camera of a given camera array fits the observations.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFit {
    pub camera: String,
    /// Frames (seen by two or more cameras) in which the camera's view was used.
    pub frames: usize,
    pub points: usize,
    /// RMS and largest reprojection error of its corners, px.
    pub rms_px: f64,
    pub max_px: f64,
}

/// Checks a camera array against observations: with every camera held at
/// `reference_from_camera` (one per camera, in order), each frame's target
/// pose is fitted to all its views (Huber), and each camera's reprojection
/// errors are reported. Nothing is rejected. Useful to compare a calibration
/// from elsewhere with [`calibrate_extrinsics`] on the same data.
pub fn evaluate_extrinsics(
    frames: &[SyncedFrame],
    cameras: &[(String, CameraModel)],
    reference_from_camera: &[Pose],
    options: &ExtrinsicsOptions,
) -> Result<Vec<CameraFit>, CalibError> {
    validate(frames, cameras, options)?;
    if reference_from_camera.len() != cameras.len() {
        return Err(CalibError::BadInput {
            what: "camera array".into(),
            problem: format!(
                "{} poses for {} cameras",
                reference_from_camera.len(),
                cameras.len()
            ),
        });
    }
    let models: Vec<CameraModel> = cameras.iter().map(|(_, model)| *model).collect();
    let names: Vec<&str> = cameras.iter().map(|(name, _)| name.as_str()).collect();
    let solved = initial::solve_views(frames, &names, &models, &options.solver).frames;
    let targets = initial::initial_targets(&solved, reference_from_camera);
    let mut per_camera: Vec<Vec<f64>> = vec![Vec::new(); cameras.len()];
    let mut frames_per_camera = vec![0; cameras.len()];
    for (frame, target) in solved.iter().zip(targets) {
        let views: Vec<(usize, &[PointObservation])> = frame
            .views
            .iter()
            .map(|view| (view.camera, view.points.as_slice()))
            .collect();
        let Some((_, residuals)) = bundle::fit_target(
            &models,
            reference_from_camera,
            &views,
            target,
            options.huber_px,
        ) else {
            continue;
        };
        for (view, view_residuals) in frame.views.iter().zip(residuals) {
            per_camera[view.camera].extend(view_residuals);
            frames_per_camera[view.camera] += 1;
        }
    }
    Ok(names
        .iter()
        .zip(per_camera)
        .zip(frames_per_camera)
        .map(|((name, residuals), frames)| CameraFit {
            camera: name.to_string(),
            frames,
            points: residuals.len(),
            rms_px: rms(&residuals),
            max_px: residuals.iter().copied().fold(0.0, f64::max),
        })
        .collect())
}

fn validate(
    frames: &[SyncedFrame],
    cameras: &[(String, CameraModel)],
    options: &ExtrinsicsOptions,
) -> Result<(), CalibError> {
    if cameras.len() < 2 {
        return Err(CalibError::TooFewViews {
            what: "cameras for extrinsics".into(),
            found: cameras.len(),
            needed: 2,
        });
    }
    for (index, (name, _)) in cameras.iter().enumerate() {
        if cameras[..index].iter().any(|(other, _)| other == name) {
            return Err(CalibError::BadInput {
                what: name.clone(),
                problem: "camera named twice".into(),
            });
        }
    }
    if !(options.huber_px.is_finite() && options.huber_px > 0.0) {
        return Err(CalibError::InvalidOption {
            what: "huber_px".into(),
            reason: format!("{} is not a positive number of pixels", options.huber_px),
        });
    }
    if options.min_shared_frames == 0 {
        return Err(CalibError::InvalidOption {
            what: "min_shared_frames".into(),
            reason: "at least one shared frame is needed".into(),
        });
    }
    for frame in frames {
        for (index, view) in frame.views.iter().enumerate() {
            if !cameras.iter().any(|(name, _)| *name == view.camera) {
                return Err(CalibError::BadInput {
                    what: format!("{}, camera {}", frame.name, view.camera),
                    problem: "view of a camera that was not given".into(),
                });
            }
            if frame.views[..index]
                .iter()
                .any(|other| other.camera == view.camera)
            {
                return Err(CalibError::BadInput {
                    what: format!("{}, camera {}", frame.name, view.camera),
                    problem: "two views of one camera in one frame".into(),
                });
            }
        }
    }
    Ok(())
}

/// Per frame, its worst view when its RMS residual is far above the median
/// view's: `(frame, view, rms_px)`, in order. Only the worst view of a
/// frame goes in one round: one bad view drags its frame's target pose and
/// with it the residuals of the frame's good views.
fn outlier_views(solution: &bundle::Solution) -> Vec<(usize, usize, f64)> {
    let mut all: Vec<f64> = solution
        .view_residuals_px
        .iter()
        .flatten()
        .map(|residuals| rms(residuals))
        .collect();
    if all.is_empty() {
        return Vec::new();
    }
    all.sort_by(f64::total_cmp);
    let median = all[all.len() / 2];
    let limit = (OUTLIER_VIEW_FACTOR * median).max(MIN_OUTLIER_VIEW_PX);
    solution
        .view_residuals_px
        .iter()
        .enumerate()
        .filter_map(|(frame, views)| {
            views
                .iter()
                .enumerate()
                .map(|(view, residuals)| (frame, view, rms(residuals)))
                .filter(|(_, _, view_rms)| *view_rms > limit)
                .max_by(|a, b| a.2.total_cmp(&b.2))
        })
        .collect()
}

/// Which views of a frame with an outlier to leave out, in descending
/// index order, with the reason. With three or more views, the one whose
/// removal lets the others agree best goes (its frame's target pose is
/// re-fitted without it); of two views, neither can be trusted.
fn outlier_in_frame(
    frame: &initial::SolvedFrame,
    models: &[CameraModel],
    reference_from_camera: &[Pose],
    reference_from_target: Pose,
    worst_rms: f64,
    huber_px: f64,
) -> Vec<(usize, String)> {
    if frame.views.len() < 3 {
        return (0..frame.views.len())
            .rev()
            .map(|view| {
                (
                    view,
                    format!(
                        "its frame's {} views disagree (worst view RMS {worst_rms:.2} px)",
                        frame.views.len()
                    ),
                )
            })
            .collect();
    }
    let mut best: Option<(usize, f64)> = None;
    for left_out in 0..frame.views.len() {
        let others: Vec<(usize, &[PointObservation])> = frame
            .views
            .iter()
            .enumerate()
            .filter(|(index, _)| *index != left_out)
            .map(|(_, view)| (view.camera, view.points.as_slice()))
            .collect();
        let Some((_, residuals)) = bundle::fit_target(
            models,
            reference_from_camera,
            &others,
            reference_from_target,
            huber_px,
        ) else {
            continue;
        };
        let worst_other = residuals.iter().map(|view| rms(view)).fold(0.0, f64::max);
        if best.is_none_or(|(_, value)| worst_other < value) {
            best = Some((left_out, worst_other));
        }
    }
    match best {
        Some((view, others_rms)) => vec![(
            view,
            format!(
                "disagrees with the frame's other views (which agree to {others_rms:.2} px RMS without it; worst view RMS {worst_rms:.2} px with it)"
            ),
        )],
        None => Vec::new(),
    }
}

/// The starting point of the next round: the last solution's poses.
fn continuation(
    solution: &bundle::Solution,
    frames: &[initial::SolvedFrame],
) -> (Vec<Pose>, Vec<Pose>) {
    debug_assert_eq!(solution.reference_from_target.len(), frames.len());
    (
        solution
            .reference_from_camera
            .iter()
            .map(|estimate| estimate.pose)
            .collect(),
        solution.reference_from_target.clone(),
    )
}

fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

fn report(
    solution: &bundle::Solution,
    frames: &[initial::SolvedFrame],
    names: &[&str],
    reference: usize,
    rejected: Vec<RejectedView>,
    unshared_frames: usize,
    mut warnings: Vec<String>,
) -> ExtrinsicsResult {
    let mut per_camera: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut frames_per_camera = vec![0; names.len()];
    let mut pairs: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    for (frame, residuals) in frames.iter().zip(&solution.view_residuals_px) {
        for (view, view_residuals) in frame.views.iter().zip(residuals) {
            per_camera[view.camera].extend_from_slice(view_residuals);
            frames_per_camera[view.camera] += 1;
        }
        for (index, first) in frame.views.iter().enumerate() {
            for second in &frame.views[index + 1..] {
                let key = (
                    first.camera.min(second.camera),
                    first.camera.max(second.camera),
                );
                *pairs.entry(key).or_default() += 1;
            }
        }
    }
    let all: Vec<f64> = per_camera.iter().flatten().copied().collect();
    let max_of = |values: &[f64]| values.iter().copied().fold(0.0, f64::max);
    let cameras = names
        .iter()
        .enumerate()
        .map(|(index, name)| CameraExtrinsics {
            camera: name.to_string(),
            reference_from_camera: solution.reference_from_camera[index],
            frames: frames_per_camera[index],
            points: per_camera[index].len(),
            rms_px: rms(&per_camera[index]),
            max_px: max_of(&per_camera[index]),
        })
        .collect::<Vec<_>>();
    for camera in &cameras {
        if camera.frames < 2 * MIN_SHARED_FRAMES && camera.camera != names[reference] {
            warnings.push(format!(
                "camera {} is placed from only {} frames",
                camera.camera, camera.frames
            ));
        }
    }
    ExtrinsicsResult {
        reference: names[reference].to_string(),
        cameras,
        shared_frames: pairs
            .into_iter()
            .map(|((first, second), count)| SharedFrames {
                first: names[first].to_string(),
                second: names[second].to_string(),
                frames: count,
            })
            .collect(),
        frames: frames
            .iter()
            .zip(&solution.reference_from_target)
            .map(|(frame, target)| FrameTarget {
                frame: frame.name.clone(),
                reference_from_target: *target,
            })
            .collect(),
        rejected,
        unshared_frames,
        rms_px: rms(&all),
        max_px: max_of(&all),
        sigma_px: solution.sigma_px,
        iterations: solution.iterations,
        warnings,
    }
}
