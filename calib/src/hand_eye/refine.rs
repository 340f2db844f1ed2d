//! Joint refinement of both hand-eye transforms over all views, with the
//! robot poses as noisy measurements, robust reprojection weights, the pixel
//! noise estimated from the residuals, and the covariance of the result.
//!
//! Each view contributes either reprojection residuals of its target points
//! or a whitened target-pose residual, plus a prior residual of its robot
//! correction. The covariance `H⁻¹` at the solution therefore holds the
//! robot noise (declared) and the observation noise (estimated): pixel σ̂²
//! from the weighted residuals over their degrees of freedom
//! `2 n − tr(H_px H⁻¹)`, with a floor; the given target-pose covariances and
//! the declared robot noise are scaled up (never down) when the residuals
//! and the robot corrections say they are optimistic.

mod model;
mod outliers;
mod robust;
mod solver;

use nalgebra::{DMatrix, SMatrix};

use super::error::HandEyeError;
pub(crate) use model::{
    camera_of_lens, lens_of, LensPrior, Observation, Problem, State, ViewModel,
};
pub(crate) use outliers::refine_rejecting_outliers;
pub use robust::RobustLoss;
use solver::{combine, minimise, Noise};

/// Rounds of (weights, noise) → minimisation; σ̂ settles in two or three.
const MAX_NOISE_ROUNDS: usize = 6;
/// Relative change of the noise levels below which the rounds stop.
const NOISE_TOLERANCE: f64 = 0.01;
/// Pixel residuals beyond this many robust σ do not enter σ̂: a Gaussian
/// corner lands there with probability e⁻⁸ ≈ 3e-4, so σ̂ of clean data is
/// biased by 0.3 % at most, while misdetections cannot inflate it.
const SIGMA_INLIER_LIMIT: f64 = 4.0;

/// How well the refined model explains one view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewResidual {
    pub view: String,
    pub fit: ViewFit,
    /// How far the refinement moved the reported robot pose: translation
    /// (m) and rotation (rad).
    pub robot_correction_m: f64,
    pub robot_correction_rad: f64,
    /// The same in units of the declared robot noise (RMS over the six
    /// components): a robot pose that does not fit its image shows here, as
    /// the correction absorbs it while the image residuals stay small.
    pub robot_correction_sigmas: f64,
}

/// The residual of a view, by the kind of its observation.
#[derive(Debug, Clone, PartialEq)]
pub enum ViewFit {
    /// Reprojection errors of the target points, px.
    Pixels {
        rms_px: f64,
        max_px: f64,
        points: usize,
    },
    /// The error of the given target pose against the predicted one, and its
    /// RMS in units of its (scaled) standard deviations.
    Pose {
        translation_m: f64,
        rotation_rad: f64,
        normalised_rms: f64,
    },
}

impl ViewResidual {
    /// The observation residual outlier rejection compares across views of
    /// one kind.
    pub(crate) fn observation_score(&self) -> f64 {
        match self.fit {
            ViewFit::Pixels { rms_px, .. } => rms_px,
            ViewFit::Pose { normalised_rms, .. } => normalised_rms,
        }
    }
}

/// Options of the refinement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RefineSettings {
    pub loss: RobustLoss,
    pub pixel_sigma_floor_px: f64,
}

/// The refined unknowns and what they rest on.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Refinement {
    pub state: State,
    /// Joint covariance of (X, Y): 12×12, X first, the geometry convention.
    pub joint_covariance: SMatrix<f64, 12, 12>,
    /// σ̂ of a pixel coordinate used in the covariance (after the floor).
    pub pixel_sigma_px: Option<f64>,
    /// σ̂ before the floor.
    pub pixel_sigma_estimate_px: Option<f64>,
    /// Variance factor applied to the given target-pose covariances (≥ 1).
    pub pose_variance_factor: Option<f64>,
    /// Variance factor applied to the declared robot-pose noise (≥ 1).
    pub robot_variance_factor: f64,
    pub views: Vec<ViewResidual>,
}

/// Noise levels measured at a solution.
struct NoiseEstimate {
    pixel_sigma_px: Option<f64>,
    pose_variance_factor: Option<f64>,
    robot_variance_factor: f64,
}

/// Refines from `initial`.
pub(crate) fn refine(
    problem: &Problem,
    initial: State,
    settings: &RefineSettings,
) -> Result<Refinement, HandEyeError> {
    let not_converged = |reason: &str| HandEyeError::RefinementFailed {
        reason: reason.to_string(),
    };
    let mut state = initial;
    let mut noise = Noise {
        pixel_sigma_px: 1.0,
        pose_scale: 1.0,
        robot_scale: 1.0,
    };
    let mut weights = Vec::new();
    let mut previous: Option<Noise> = None;
    for _ in 0..MAX_NOISE_ROUNDS {
        let residuals = all_residuals(problem, &state)
            .ok_or_else(|| not_converged("a target point left the camera model's domain"))?;
        let norms: Vec<f64> = residuals
            .iter()
            .flat_map(|view| view.pixels.iter().map(|pixel| pixel.norm()))
            .collect();
        noise.pixel_sigma_px = robust::median_sigma(norms)
            .map_or(1.0, |sigma| sigma.max(settings.pixel_sigma_floor_px));
        weights = residuals
            .iter()
            .map(|view| {
                view.pixels
                    .iter()
                    .map(|pixel| settings.loss.weight(pixel.norm() / noise.pixel_sigma_px))
                    .collect()
            })
            .collect();
        state = minimise(problem, state, &weights, &noise)
            .ok_or_else(|| not_converged("a target point left the camera model's domain"))?;
        let estimate = estimate_noise(problem, &state, &weights, &noise)
            .ok_or_else(|| not_converged("the information matrix is singular"))?;
        noise.pose_scale = estimate.pose_variance_factor.unwrap_or(1.0).sqrt();
        noise.robot_scale = estimate.robot_variance_factor.sqrt();
        let settled = previous.is_some_and(|previous| {
            relative_change(previous.pixel_sigma_px, noise.pixel_sigma_px) < NOISE_TOLERANCE
                && relative_change(previous.pose_scale, noise.pose_scale) < NOISE_TOLERANCE
                && relative_change(previous.robot_scale, noise.robot_scale) < NOISE_TOLERANCE
        });
        if settled {
            break;
        }
        previous = Some(noise);
    }
    let estimate = estimate_noise(problem, &state, &weights, &noise)
        .ok_or_else(|| not_converged("the information matrix is singular"))?;
    let final_noise = Noise {
        pixel_sigma_px: estimate
            .pixel_sigma_px
            .map_or(1.0, |sigma| sigma.max(settings.pixel_sigma_floor_px)),
        pose_scale: estimate.pose_variance_factor.unwrap_or(1.0).sqrt(),
        robot_scale: estimate.robot_variance_factor.sqrt(),
    };
    let linearisation = model::linearise(problem, &state, &weights)
        .ok_or_else(|| not_converged("a target point left the camera model's domain"))?;
    let (information, _, _) = combine(&linearisation, &final_noise);
    let covariance = information
        .cholesky()
        .map(|cholesky| cholesky.inverse())
        .ok_or_else(|| not_converged("the information matrix is singular"))?;
    let joint_covariance = SMatrix::<f64, 12, 12>::from_fn(|row, column| {
        0.5 * (covariance[(row, column)] + covariance[(column, row)])
    });
    let views = view_fits(problem, &state, final_noise.pose_scale)
        .ok_or_else(|| not_converged("a target point left the camera model's domain"))?;
    Ok(Refinement {
        state,
        joint_covariance,
        pixel_sigma_px: estimate
            .pixel_sigma_px
            .map(|sigma| sigma.max(settings.pixel_sigma_floor_px)),
        pixel_sigma_estimate_px: estimate.pixel_sigma_px,
        pose_variance_factor: estimate.pose_variance_factor,
        robot_variance_factor: estimate.robot_variance_factor,
        views,
    })
}

fn relative_change(before: f64, after: f64) -> f64 {
    (after - before).abs() / before.abs().max(1e-300)
}

fn all_residuals(problem: &Problem, state: &State) -> Option<Vec<model::ViewResiduals>> {
    (0..problem.views.len())
        .map(|view| model::view_residuals(problem, state, view))
        .collect()
}

/// σ̂ of the pixels and the variance factor of the given target poses at a
/// solution, each over its own degrees of freedom: the residual count less
/// the parameters that group of residuals determines, `tr(H_group H⁻¹)`.
/// Pixel σ̂ counts only residuals within [`SIGMA_INLIER_LIMIT`] robust σ.
fn estimate_noise(
    problem: &Problem,
    state: &State,
    weights: &[Vec<f64>],
    noise: &Noise,
) -> Option<NoiseEstimate> {
    let linearisation = model::linearise(problem, state, weights)?;
    let (information, _, _) = combine(&linearisation, noise);
    let covariance = information.cholesky()?.inverse();
    let absorbed = |group: &DMatrix<f64>, scale: f64| {
        group.component_mul(&covariance.transpose()).sum() / scale.powi(2)
    };
    let mut point_count = 0usize;
    let mut pose_count = 0usize;
    for view in &problem.views {
        match &view.observation {
            Observation::Points(points) => point_count += points.len(),
            Observation::Pose { .. } => pose_count += 1,
        }
    }
    let pixel_sigma_px = if point_count > 0 {
        // The inliers' squared residuals over their degrees of freedom, the
        // parameters they determine counted in proportion.
        let limit = SIGMA_INLIER_LIMIT * noise.pixel_sigma_px;
        let (mut inlier_sum, mut inliers) = (0.0, 0usize);
        for view in all_residuals(problem, state)? {
            for residual in view.pixels.iter().map(|pixel| pixel.norm()) {
                if residual <= limit {
                    inlier_sum += residual * residual;
                    inliers += 1;
                }
            }
        }
        let residuals = (2 * inliers) as f64;
        let share = inliers as f64 / point_count as f64;
        let freedom =
            residuals - share * absorbed(&linearisation.pixels.information, noise.pixel_sigma_px);
        Some((inlier_sum / freedom.max(0.5 * residuals).max(1.0)).sqrt())
    } else {
        None
    };
    let pose_variance_factor = (pose_count > 0).then(|| {
        let residuals = (6 * pose_count) as f64;
        let freedom = residuals - absorbed(&linearisation.poses.information, noise.pose_scale);
        (linearisation.poses.cost / freedom.max(0.5 * residuals)).max(1.0)
    });
    // The robot corrections against the declared robot noise, over their
    // own degrees of freedom: a robot less accurate than declared scales
    // its noise up (never down, as for the target poses).
    let robot_variance_factor = {
        let residuals = (6 * problem.views.len()) as f64;
        let freedom = residuals - absorbed(&linearisation.priors.information, noise.robot_scale);
        (linearisation.priors.cost / freedom.max(0.5 * residuals)).max(1.0)
    };
    Some(NoiseEstimate {
        pixel_sigma_px,
        pose_variance_factor,
        robot_variance_factor,
    })
}

/// Per-view residual summaries at the solution.
fn view_fits(problem: &Problem, state: &State, pose_scale: f64) -> Option<Vec<ViewResidual>> {
    let mut fits = Vec::with_capacity(problem.views.len());
    for (index, view) in problem.views.iter().enumerate() {
        let residuals = model::view_residuals(problem, state, index)?;
        let fit = match (
            &view.observation,
            residuals.whitened_pose,
            residuals.pose_error,
        ) {
            (Observation::Pose { .. }, Some(whitened), Some(error)) => ViewFit::Pose {
                translation_m: error.fixed_rows::<3>(0).norm(),
                rotation_rad: error.fixed_rows::<3>(3).norm(),
                normalised_rms: (whitened.norm_squared() / 6.0).sqrt() / pose_scale,
            },
            _ => {
                let norms: Vec<f64> = residuals.pixels.iter().map(|pixel| pixel.norm()).collect();
                let sum_sq: f64 = norms.iter().map(|norm| norm * norm).sum();
                ViewFit::Pixels {
                    rms_px: (sum_sq / norms.len().max(1) as f64).sqrt(),
                    max_px: norms.iter().copied().fold(0.0, f64::max),
                    points: norms.len(),
                }
            }
        };
        let correction = &state.robot_corrections[index];
        fits.push(ViewResidual {
            view: view.name.clone(),
            fit,
            robot_correction_m: correction.fixed_rows::<3>(0).norm(),
            robot_correction_rad: correction.fixed_rows::<3>(3).norm(),
            robot_correction_sigmas: (residuals.whitened_correction.norm_squared() / 6.0).sqrt(),
        });
    }
    Some(fits)
}
