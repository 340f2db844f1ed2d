//! The hand-eye pipeline: target poses per view → observability check →
//! closed-form solutions → convention sanity check → joint refinement with
//! outlier-view rejection → result with covariance.

use charuco::{solve_pose, PoseSolverParams};
use geometry::{CameraModel, Pose, PoseWithCovariance, Tangent6};
use nalgebra::Matrix6;

use super::averaging::PoseSpread;
use super::closed_form::{solve_all, ClosedFormEstimate};
use super::consistency::check_consistency;
use super::error::HandEyeError;
use super::observability::{check_observability, MIN_VIEWS};
use super::refine::{
    camera_of_lens, lens_of, refine_rejecting_outliers, LensPrior, Observation, Problem,
    RefineSettings, RobustLoss, State, ViewModel,
};
use super::result::{HandEyeResult, PixelResidual, RejectedView};
use super::{HandEyeSetup, HandEyeView, TargetObservation, ViewFit};
use crate::CalibError;

/// The closed form whose per-view target estimates agree best starts the
/// refinement; a millimetre and a milliradian of spread count alike.
const START_SPREAD_M_PER_RAD: f64 = 1.0;
/// A robot pose moved by more than this many σ of the declared robot noise
/// (RMS over six components) earns a warning: the noise is underestimated
/// or that pose is off.
const ROBOT_CORRECTION_WARNING_SIGMAS: f64 = 4.0;
/// More than this fraction of the views rejected earns a warning.
const REJECTED_FRACTION_WARNING: f64 = 0.2;
/// Given target-pose covariances whose σ had to grow by more than this
/// factor earn a warning (below it the difference is within what 6 n
/// residuals can tell).
const POSE_SCALE_WARNING: f64 = 1.5;

/// Options of [`calibrate_hand_eye`].
#[derive(Debug, Clone, Copy)]
pub struct HandEyeOptions {
    /// σ of each translation component of a reported robot pose, metres.
    pub robot_translation_sigma_m: f64,
    /// σ of each rotation component of a reported robot pose, radians.
    pub robot_rotation_sigma_rad: f64,
    /// Down-weighting of large reprojection residuals.
    pub loss: RobustLoss,
    /// Lower bound of the pixel σ̂ used in the covariance, px: below it the
    /// residuals say more about luck than about the detector.
    pub pixel_sigma_floor_px: f64,
    /// A view whose residual exceeds this many medians (of views of its kind)
    /// is rejected.
    pub outlier_factor: f64,
    /// Outlier rejection never leaves fewer views than this (at least 3).
    pub min_views: usize,
    /// Solver of the per-view target poses of point observations (the
    /// closed forms need them).
    pub pose_solver: PoseSolverParams,
    /// Refine the lens too, with these standard deviations of its calibrated
    /// fx, fy, cx, cy (px), k1, k2, p1, p2, k3 as the prior; `None` keeps
    /// the lens fixed.
    pub lens_sigmas: Option<[f64; 9]>,
}

impl Default for HandEyeOptions {
    fn default() -> Self {
        HandEyeOptions {
            robot_translation_sigma_m: 1e-4,
            robot_rotation_sigma_rad: 0.01f64.to_radians(),
            loss: RobustLoss::Huber,
            pixel_sigma_floor_px: 0.02,
            outlier_factor: 3.0,
            min_views: MIN_VIEWS,
            pose_solver: PoseSolverParams::default(),
            lens_sigmas: None,
        }
    }
}

impl HandEyeOptions {
    fn validate(&self) -> Result<(), HandEyeError> {
        let invalid = |what: &str, reason: &str| {
            Err(HandEyeError::InvalidOption {
                what: what.to_string(),
                reason: reason.to_string(),
            })
        };
        let positive = |value: f64| value.is_finite() && value > 0.0;
        if !positive(self.robot_translation_sigma_m) {
            return invalid(
                "robot_translation_sigma_m",
                "must be a positive number of metres",
            );
        }
        if !positive(self.robot_rotation_sigma_rad) {
            return invalid(
                "robot_rotation_sigma_rad",
                "must be a positive number of radians",
            );
        }
        if !positive(self.pixel_sigma_floor_px) {
            return invalid(
                "pixel_sigma_floor_px",
                "must be a positive number of pixels",
            );
        }
        if !(self.outlier_factor.is_finite() && self.outlier_factor > 1.0) {
            return invalid("outlier_factor", "must be a number of medians above 1");
        }
        if self.min_views < MIN_VIEWS {
            return invalid(
                "min_views",
                "must be at least 3 (two motions about different axes)",
            );
        }
        Ok(())
    }

    /// `Σ_robot^(-1/2)`.
    fn robot_whitening(&self) -> Matrix6<f64> {
        let t = 1.0 / self.robot_translation_sigma_m;
        let r = 1.0 / self.robot_rotation_sigma_rad;
        Matrix6::from_diagonal(&Tangent6::new(t, t, t, r, r, r))
    }
}

/// Calibrates `setup` from `views`. `camera` is needed when views observe
/// target points (it is not refined: calibrate intrinsics first).
///
/// Fails, rather than returning a result that looks valid, when there are too
/// few views, too little rotation or rotations about one axis only, or when
/// the poses are inconsistent (naming the convention that would fix them).
pub fn calibrate_hand_eye(
    setup: &HandEyeSetup,
    views: &[HandEyeView],
    camera: Option<&CameraModel>,
    options: &HandEyeOptions,
) -> Result<HandEyeResult, CalibError> {
    options.validate()?;
    let mounting = setup.mounting;
    let mut rejected = Vec::new();
    let mut prepared = Vec::new();
    for view in views {
        match prepare(view, camera, options)? {
            Ok(view) => prepared.push(view),
            Err(reason) => rejected.push(RejectedView {
                view: view.name.clone(),
                reason,
            }),
        }
    }
    let hands: Vec<Pose> = prepared
        .iter()
        .map(|view| mounting.hand(&view.base_from_flange))
        .collect();
    let cameras: Vec<Pose> = prepared
        .iter()
        .map(|view| view.camera_from_target)
        .collect();
    check_observability(&hands, mounting)?;

    let closed_form = solve_all(&hands, &cameras);
    let mut warnings: Vec<String> = super::closed_form::HandEyeMethod::ALL
        .iter()
        .filter(|method| {
            !closed_form
                .iter()
                .any(|estimate| estimate.method == **method)
        })
        .map(|method| format!("{} gave no closed-form solution", method.name()))
        .collect();
    let robots: Vec<Pose> = prepared.iter().map(|view| view.base_from_flange).collect();
    if let Some(warning) = check_consistency(mounting, &robots, &cameras)? {
        warnings.push(warning);
    }
    let Some(start) = closed_form
        .iter()
        .min_by(|a, b| start_score(&a.target_spread).total_cmp(&start_score(&b.target_spread)))
    else {
        return Err(HandEyeError::RefinementFailed {
            reason: "no closed-form method gave a starting point".to_string(),
        }
        .into());
    };

    let has_points = prepared
        .iter()
        .any(|view| matches!(view.observation, Observation::Points(_)));
    let lens = match (options.lens_sigmas, camera) {
        (Some(sigmas), Some(camera)) if has_points => Some(LensPrior {
            start: lens_of(camera),
            sigmas,
        }),
        _ => None,
    };
    let problem = Problem {
        mounting,
        camera,
        views: prepared,
        robot_whitening: options.robot_whitening(),
        lens,
    };
    let views_before = problem.views.len();
    let mut initial = State::new(
        start.parent_from_camera,
        start.parent_from_target,
        problem.views.len(),
    );
    initial.lens = lens.map(|prior| prior.start);
    let settings = RefineSettings {
        loss: options.loss,
        pixel_sigma_floor_px: options.pixel_sigma_floor_px,
    };
    let outcome = refine_rejecting_outliers(
        problem,
        initial,
        &settings,
        options.outlier_factor,
        options.min_views,
    )?;
    warnings.extend(outcome.notes.iter().cloned());
    rejected.extend(outcome.rejected.iter().cloned());
    let refinement = outcome.refinement;
    let used_hands: Vec<Pose> = outcome
        .problem
        .views
        .iter()
        .map(|view| mounting.hand(&view.base_from_flange))
        .collect();
    let motion = check_observability(&used_hands, mounting)?;

    warnings.extend(noise_warnings(
        &refinement.views,
        refinement.pixel_sigma_estimate_px,
        refinement.pose_variance_factor,
        refinement.robot_variance_factor,
        options,
    ));
    if rejected.len() as f64 > REJECTED_FRACTION_WARNING * views.len() as f64 {
        warnings.push(format!(
            "{} of {} views rejected: check the detections and the robot-pose log",
            rejected.len(),
            views.len()
        ));
    }
    // The consistency figure of the data sets' READMEs: the target's pose in
    // its parent from each kept view (reported robot pose, its own target
    // pose) with the refined camera transform, about their mean.
    // With a refined lens, each view's own target pose is solved again with it.
    let refined_camera = refinement.state.lens.as_ref().map(camera_of_lens);
    let per_view_targets: Vec<Pose> = outcome
        .problem
        .views
        .iter()
        .map(|view| {
            let camera_from_target = match (&refined_camera, &view.observation) {
                (Some(camera), Observation::Points(points)) => {
                    solve_pose(points, camera, &options.pose_solver)
                        .map_or(view.camera_from_target, |estimate| {
                            estimate.camera_from_target.pose
                        })
                }
                _ => view.camera_from_target,
            };
            mounting.hand(&view.base_from_flange)
                * refinement.state.parent_from_camera
                * camera_from_target
        })
        .collect();
    let target_spread = super::averaging::mean_and_spread(&per_view_targets)
        .map(|(_, spread)| spread)
        .unwrap_or(PoseSpread {
            translation_m: f64::NAN,
            rotation_rad: f64::NAN,
        });
    let joint = refinement.joint_covariance;
    let block = |start: usize| -> Matrix6<f64> { joint.fixed_view::<6, 6>(start, start).into() };
    Ok(HandEyeResult {
        setup: setup.clone(),
        parent_from_camera: PoseWithCovariance::new(refinement.state.parent_from_camera, block(0)),
        parent_from_target: PoseWithCovariance::new(refinement.state.parent_from_target, block(6)),
        joint_covariance: joint,
        closed_form: closed_form_on_kept_views(closed_form, &outcome.problem, views_before),
        residual_px: pixel_residual(&refinement.views),
        pixel_sigma_px: refinement.pixel_sigma_px,
        pose_variance_factor: refinement.pose_variance_factor,
        views: refinement.views,
        views_rejected: rejected,
        motion,
        target_spread,
        refined_camera,
        warnings,
    })
}

fn start_score(spread: &PoseSpread) -> f64 {
    spread.translation_m + START_SPREAD_M_PER_RAD * spread.rotation_rad
}

/// The closed forms on the views the refinement kept, so that the comparison
/// with the refined result is on the same data.
fn closed_form_on_kept_views(
    first: Vec<ClosedFormEstimate>,
    kept: &Problem,
    views_before: usize,
) -> Vec<ClosedFormEstimate> {
    if kept.views.len() == views_before {
        return first;
    }
    let hands: Vec<Pose> = kept
        .views
        .iter()
        .map(|view| kept.mounting.hand(&view.base_from_flange))
        .collect();
    let cameras: Vec<Pose> = kept
        .views
        .iter()
        .map(|view| view.camera_from_target)
        .collect();
    solve_all(&hands, &cameras)
}

/// Validates a view and finds its target pose: `Ok(Err(reason))` rejects
/// the view, `Err` refuses the whole calibration.
fn prepare(
    view: &HandEyeView,
    camera: Option<&CameraModel>,
    options: &HandEyeOptions,
) -> Result<Result<ViewModel, String>, HandEyeError> {
    let invalid = |reason: &str| HandEyeError::InvalidView {
        view: view.name.clone(),
        reason: reason.to_string(),
    };
    let robot = view.base_from_flange;
    let finite = robot.translation.vector.iter().all(|v| v.is_finite())
        && robot.rotation.coords.iter().all(|v| v.is_finite());
    if !finite {
        return Err(invalid("the robot pose is not finite"));
    }
    let (observation, camera_from_target) = match &view.observation {
        TargetObservation::Points(points) => {
            let Some(camera) = camera else {
                return Err(HandEyeError::NoCameraModel {
                    view: view.name.clone(),
                });
            };
            match solve_pose(points, camera, &options.pose_solver) {
                Ok(estimate) => (
                    Observation::Points(points.clone()),
                    estimate.camera_from_target.pose,
                ),
                Err(rejection) => return Ok(Err(format!("no target pose: {rejection}"))),
            }
        }
        TargetObservation::Pose(estimate) => {
            let Some(cholesky) = estimate.covariance.cholesky() else {
                return Err(invalid(
                    "the target-pose covariance is not positive definite",
                ));
            };
            let Some(whitening) = cholesky.l().try_inverse() else {
                return Err(invalid(
                    "the target-pose covariance is not positive definite",
                ));
            };
            (
                Observation::Pose {
                    camera_from_target: estimate.pose,
                    whitening,
                },
                estimate.pose,
            )
        }
    };
    Ok(Ok(ViewModel {
        name: view.name.clone(),
        base_from_flange: robot,
        observation,
        camera_from_target,
    }))
}

/// RMS and largest reprojection residual over every point of the views used.
fn pixel_residual(views: &[super::ViewResidual]) -> Option<PixelResidual> {
    let mut sum_sq = 0.0;
    let mut count = 0usize;
    let mut max_px: f64 = 0.0;
    for view in views {
        if let ViewFit::Pixels {
            rms_px,
            max_px: view_max,
            points,
        } = view.fit
        {
            sum_sq += rms_px * rms_px * points as f64;
            count += points;
            max_px = max_px.max(view_max);
        }
    }
    (count > 0).then(|| PixelResidual {
        rms_px: (sum_sq / count as f64).sqrt(),
        max_px,
    })
}

/// Warnings about the noise the refinement found.
fn noise_warnings(
    views: &[super::ViewResidual],
    pixel_sigma_estimate_px: Option<f64>,
    pose_variance_factor: Option<f64>,
    robot_variance_factor: f64,
    options: &HandEyeOptions,
) -> Vec<String> {
    let mut warnings = Vec::new();
    if robot_variance_factor.sqrt() > POSE_SCALE_WARNING {
        warnings.push(format!(
            "the robot poses are {:.2}× noisier than the declared {:.2} mm / {:.3}°: the \
             refinement and its covariance use the larger noise",
            robot_variance_factor.sqrt(),
            options.robot_translation_sigma_m * 1e3,
            options.robot_rotation_sigma_rad.to_degrees()
        ));
    }
    if let Some(sigma) = pixel_sigma_estimate_px {
        if sigma < options.pixel_sigma_floor_px {
            warnings.push(format!(
                "pixel σ̂ {sigma:.3} px is below the floor; the covariance uses {:.3} px",
                options.pixel_sigma_floor_px
            ));
        }
    }
    if let Some(factor) = pose_variance_factor {
        if factor.sqrt() > POSE_SCALE_WARNING {
            warnings.push(format!(
                "the given target-pose covariances are optimistic: their σ were scaled by {:.2}× \
                 to match the residuals",
                factor.sqrt()
            ));
        }
    }
    if let Some(worst) = views.iter().max_by(|a, b| {
        a.robot_correction_sigmas
            .total_cmp(&b.robot_correction_sigmas)
    }) {
        let sigmas = worst.robot_correction_sigmas;
        if sigmas > ROBOT_CORRECTION_WARNING_SIGMAS {
            warnings.push(format!(
                "the robot pose of view {} was corrected by {:.2} mm / {:.3}° ({sigmas:.1}σ of the \
                 declared robot noise): the noise is underestimated or that pose is off",
                worst.view,
                worst.robot_correction_m * 1e3,
                worst.robot_correction_rad.to_degrees()
            ));
        }
    }
    warnings
}
