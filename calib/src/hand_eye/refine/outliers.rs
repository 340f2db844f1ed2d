//! Outlier-view rejection: a view whose residual is far above the median of
//! its kind (a robot pose logged for the wrong image, a misdetected target)
//! is dropped and the refinement repeated, one view at a time, never below
//! the minimum number of views nor into an unobservable set.

use super::{refine, Problem, RefineSettings, Refinement, State, ViewFit};
use crate::hand_eye::error::HandEyeError;
use crate::hand_eye::observability::check_observability;
use crate::hand_eye::result::RejectedView;

/// Below half a pixel RMS no view is wrong enough to drop, whatever the
/// median (sharp images can reach 0.05 px).
const MIN_OUTLIER_RMS_PX: f64 = 0.5;
/// A pose view within three standard deviations (RMS over its six
/// components) is never dropped.
const MIN_OUTLIER_NORMALISED: f64 = 3.0;
/// Nor is a view whose robot pose moved by less than three σ of the declared
/// robot noise (RMS over six components, χ² ≈ 54).
const MIN_OUTLIER_CORRECTION_SIGMAS: f64 = 3.0;

/// The refinement after rejection, and what was rejected.
#[derive(Debug, Clone)]
pub(crate) struct OutlierRejection<'a> {
    /// The views kept.
    pub problem: Problem<'a>,
    pub refinement: Refinement,
    pub rejected: Vec<RejectedView>,
    /// Why a view that looked like an outlier was kept.
    pub notes: Vec<String>,
}

/// Refines, dropping the worst outlier view and refining again while one is
/// found; `factor` is how many medians make an outlier.
pub(crate) fn refine_rejecting_outliers<'a>(
    mut problem: Problem<'a>,
    mut state: State,
    settings: &RefineSettings,
    factor: f64,
    min_views: usize,
) -> Result<OutlierRejection<'a>, HandEyeError> {
    let mut rejected = Vec::new();
    let mut notes = Vec::new();
    loop {
        let refinement = refine(&problem, state, settings)?;
        let Some((index, reason)) = worst_outlier(&refinement, factor) else {
            return Ok(OutlierRejection {
                problem,
                refinement,
                rejected,
                notes,
            });
        };
        let name = problem.views[index].name.clone();
        let mut remaining = problem.clone();
        remaining.views.remove(index);
        let blocker = if problem.views.len() <= min_views {
            Some(format!(
                "only {} views would remain",
                problem.views.len() - 1
            ))
        } else if !is_observable(&remaining) {
            Some("without it the rotations would not determine the calibration".to_string())
        } else {
            None
        };
        if let Some(blocker) = blocker {
            notes.push(format!(
                "view {name} looks like an outlier ({reason}) but is kept: {blocker}"
            ));
            return Ok(OutlierRejection {
                problem,
                refinement,
                rejected,
                notes,
            });
        }
        rejected.push(RejectedView { view: name, reason });
        state = refinement.state.without(index);
        problem = remaining;
    }
}

fn is_observable(problem: &Problem) -> bool {
    let hands: Vec<_> = problem
        .views
        .iter()
        .map(|view| problem.mounting.hand(&view.base_from_flange))
        .collect();
    check_observability(&hands, problem.mounting).is_ok()
}

/// The median of `values`, `None` when empty.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied()
}

/// The view that is the largest multiple of the median, in its observation
/// residual (against views of its kind) or in its robot correction, if that
/// multiple exceeds `factor` and the measure its absolute floor.
fn worst_outlier(refinement: &Refinement, factor: f64) -> Option<(usize, String)> {
    let views = &refinement.views;
    let observation_median = |pixels: bool| {
        median(
            views
                .iter()
                .filter(|view| matches!(view.fit, ViewFit::Pixels { .. }) == pixels)
                .map(|view| view.observation_score())
                .collect(),
        )
    };
    let pixel_median = observation_median(true);
    let pose_median = observation_median(false);
    let correction_median = median(
        views
            .iter()
            .map(|view| view.robot_correction_sigmas)
            .collect(),
    )?;
    let mut candidates = Vec::new();
    for (index, view) in views.iter().enumerate() {
        let (median, floor, unit) = match view.fit {
            ViewFit::Pixels { .. } => (pixel_median, MIN_OUTLIER_RMS_PX, " px"),
            ViewFit::Pose { .. } => (pose_median, MIN_OUTLIER_NORMALISED, "σ"),
        };
        if let Some(median) = median {
            let score = view.observation_score();
            let ratio = score / median.max(1e-12);
            if ratio > factor && score > floor {
                let reason = format!(
                    "residual RMS {score:.2}{unit} is {ratio:.1}× the median {median:.2}{unit} of the views"
                );
                candidates.push((index, ratio, reason));
            }
        }
        let sigmas = view.robot_correction_sigmas;
        let ratio = sigmas / correction_median.max(1e-12);
        if ratio > factor && sigmas > MIN_OUTLIER_CORRECTION_SIGMAS {
            let reason = format!(
                "its robot pose had to move by {:.2} mm / {:.3}° to fit the image ({sigmas:.1}σ of \
                 the declared robot noise, {ratio:.1}× the median view): robot pose and image \
                 do not belong together",
                view.robot_correction_m * 1e3,
                view.robot_correction_rad.to_degrees()
            );
            candidates.push((index, ratio, reason));
        }
    }
    candidates
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(index, _, reason)| (index, reason))
}
