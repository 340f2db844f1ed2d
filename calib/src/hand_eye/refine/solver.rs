//! Levenberg–Marquardt over the joint problem, with fixed robust weights
//! and noise levels (the caller iterates those).
//!
//! The normal equations are dense: 12 + 6 n parameters for n views (a few
//! hundred), where a Cholesky factorisation costs well under a millisecond.

use nalgebra::{DMatrix, DVector};

use super::model::{linearise, view_residuals, Linearisation, Problem, State};

/// Iterations of one minimisation; from a closed-form start it converges in
/// under ten.
const MAX_ITERATIONS: usize = 50;
/// A relative cost decrease below this ends the minimisation.
const COST_TOLERANCE: f64 = 1e-12;
/// The damping starts small (the closed form is close) and gives up when it
/// has grown past any sensible value.
const INITIAL_DAMPING: f64 = 1e-4;
const MAX_DAMPING: f64 = 1e10;

/// The noise levels the residual groups are divided by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Noise {
    /// σ of a pixel coordinate, px.
    pub pixel_sigma_px: f64,
    /// Multiplier of the given target-pose standard deviations.
    pub pose_scale: f64,
    /// Multiplier of the declared robot-pose standard deviations.
    pub robot_scale: f64,
}

/// The combined normal equations `H`, `g` and cost under `noise`.
pub(super) fn combine(
    linearisation: &Linearisation,
    noise: &Noise,
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let pixel = 1.0 / noise.pixel_sigma_px.powi(2);
    let pose = 1.0 / noise.pose_scale.powi(2);
    let robot = 1.0 / noise.robot_scale.powi(2);
    let information = &linearisation.pixels.information * pixel
        + &linearisation.poses.information * pose
        + &linearisation.priors.information * robot
        + &linearisation.lens.information;
    let gradient = &linearisation.pixels.gradient * pixel
        + &linearisation.poses.gradient * pose
        + &linearisation.priors.gradient * robot
        + &linearisation.lens.gradient;
    let cost = linearisation.pixels.cost * pixel
        + linearisation.poses.cost * pose
        + linearisation.priors.cost * robot
        + linearisation.lens.cost;
    (information, gradient, cost)
}

/// The cost at `state` without Jacobians; infinite outside the model's domain.
pub(super) fn cost(problem: &Problem, state: &State, weights: &[Vec<f64>], noise: &Noise) -> f64 {
    let mut total = 0.0;
    for (view, view_weights) in weights.iter().enumerate().take(problem.views.len()) {
        let Some(residuals) = view_residuals(problem, state, view) else {
            return f64::INFINITY;
        };
        let pixels: f64 = residuals
            .pixels
            .iter()
            .zip(view_weights)
            .map(|(residual, weight)| weight * residual.norm_squared())
            .sum();
        total += pixels / noise.pixel_sigma_px.powi(2);
        if let Some(pose) = residuals.whitened_pose {
            total += pose.norm_squared() / noise.pose_scale.powi(2);
        }
        total += residuals.whitened_correction.norm_squared() / noise.robot_scale.powi(2);
    }
    if let (Some(prior), Some(lens)) = (&problem.lens, &state.lens) {
        total += (0..lens.len())
            .map(|i| ((lens[i] - prior.start[i]) / prior.sigmas[i]).powi(2))
            .sum::<f64>();
    }
    total
}

/// Minimises the cost from `state`; `None` when the start is outside the
/// model's domain.
pub(super) fn minimise(
    problem: &Problem,
    mut state: State,
    weights: &[Vec<f64>],
    noise: &Noise,
) -> Option<State> {
    let mut damping = INITIAL_DAMPING;
    let mut linearisation = linearise(problem, &state, weights)?;
    for _ in 0..MAX_ITERATIONS {
        let (information, gradient, current_cost) = combine(&linearisation, noise);
        let mut accepted = None;
        while damping < MAX_DAMPING {
            let mut damped = information.clone();
            for i in 0..damped.nrows() {
                damped[(i, i)] += damping * information[(i, i)] + 1e-12;
            }
            let Some(cholesky) = damped.cholesky() else {
                damping *= 10.0;
                continue;
            };
            let step = cholesky.solve(&(-&gradient));
            let candidate = state.retract(&step);
            let candidate_cost = cost(problem, &candidate, weights, noise);
            if candidate_cost < current_cost {
                damping = (damping * 0.3).max(1e-12);
                accepted = Some((candidate, candidate_cost));
                break;
            }
            damping *= 10.0;
        }
        let Some((candidate, candidate_cost)) = accepted else {
            break;
        };
        state = candidate;
        let Some(next) = linearise(problem, &state, weights) else {
            break;
        };
        linearisation = next;
        if (current_cost - candidate_cost) <= COST_TOLERANCE * current_cost.max(1e-300) {
            break;
        }
    }
    Some(state)
}
