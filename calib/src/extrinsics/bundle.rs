//! The joint adjustment of every camera's `reference_from_camera` and every
//! frame's `reference_from_target`: Levenberg–Marquardt on dense normal
//! equations, Huber-weighted (IRLS), covariance σ̂² (JᵀWJ)⁻¹.
//!
//! A corner `p` of frame `f` seen by camera `c` lands at
//! `project(C_c⁻¹ · T_f · p)`. Perturbing `T_f` by `δ_T` (the `geometry`
//! convention) moves the camera-frame point by `R_Cᵀ [I, −[R_T p]×] δ_T`;
//! perturbing `C_c` by `δ_C` moves it by `[−R_Cᵀ, R_Cᵀ [T_f p − t_C]×] δ_C`.

use geometry::{
    perturb, point_jacobian, skew, CameraModel, Covariance6, Pose, PoseWithCovariance, Tangent6,
};
use nalgebra::{DMatrix, DVector, Matrix2x6, Matrix3, Matrix3x6, Point3, Vector2};

use super::initial::SolvedFrame;
use crate::CalibError;

/// Levenberg–Marquardt iterations; from the PnP start it takes 5–15.
const MAX_ITERATIONS: usize = 100;
/// Converged when an accepted step lowers the cost by less than this share.
const RELATIVE_COST_TOLERANCE: f64 = 1e-12;
const INITIAL_DAMPING: f64 = 1e-4;
const MAX_DAMPING: f64 = 1e12;

pub(crate) struct Problem<'a> {
    pub models: &'a [CameraModel],
    pub reference: usize,
    pub frames: &'a [SolvedFrame],
    pub huber_px: f64,
}

pub(crate) struct Solution {
    /// Per camera, with its marginal covariance (zero for the reference).
    pub reference_from_camera: Vec<PoseWithCovariance>,
    pub reference_from_target: Vec<Pose>,
    /// Per frame, per view, per point: the reprojection error, px.
    pub view_residuals_px: Vec<Vec<Vec<f64>>>,
    pub sigma_px: f64,
    pub iterations: usize,
}

/// Where each camera's and frame's six parameters start in the state.
struct Layout {
    camera_offset: Vec<Option<usize>>,
    frames_start: usize,
    size: usize,
}

impl Layout {
    fn new(cameras: usize, reference: usize, frames: usize) -> Layout {
        let mut next = 0;
        let camera_offset = (0..cameras)
            .map(|camera| {
                (camera != reference).then(|| {
                    next += 6;
                    next - 6
                })
            })
            .collect();
        Layout {
            camera_offset,
            frames_start: next,
            size: next + 6 * frames,
        }
    }

    fn frame_offset(&self, frame: usize) -> usize {
        self.frames_start + 6 * frame
    }
}

/// The normal equations at one state.
struct Linearised {
    hessian: DMatrix<f64>,
    gradient: DVector<f64>,
    /// Sum of w·e² (what σ̂² is taken from).
    weighted_squares: f64,
    residual_count: usize,
}

pub(crate) fn adjust(
    problem: &Problem,
    mut reference_from_camera: Vec<Pose>,
    mut reference_from_target: Vec<Pose>,
) -> Result<Solution, CalibError> {
    let layout = Layout::new(
        problem.models.len(),
        problem.reference,
        problem.frames.len(),
    );
    reference_from_camera[problem.reference] = Pose::identity();
    let Some(mut cost) = robust_cost(problem, &reference_from_camera, &reference_from_target)
    else {
        return Err(CalibError::NotConverged {
            reason: "a corner lies behind its camera at the initial poses".into(),
        });
    };
    let mut damping = INITIAL_DAMPING;
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        let Some(linearised) = linearise(
            problem,
            &layout,
            &reference_from_camera,
            &reference_from_target,
        ) else {
            break;
        };
        let mut accepted = false;
        while damping < MAX_DAMPING {
            let mut damped = linearised.hessian.clone();
            for index in 0..layout.size {
                damped[(index, index)] += damping * linearised.hessian[(index, index)].max(1e-9);
            }
            let Some(cholesky) = damped.cholesky() else {
                damping *= 10.0;
                continue;
            };
            let step = cholesky.solve(&linearised.gradient);
            let (cameras, targets) = stepped(
                &layout,
                &reference_from_camera,
                &reference_from_target,
                &step,
            );
            match robust_cost(problem, &cameras, &targets) {
                Some(new_cost) if new_cost < cost => {
                    let decrease = (cost - new_cost) / cost.max(f64::MIN_POSITIVE);
                    reference_from_camera = cameras;
                    reference_from_target = targets;
                    cost = new_cost;
                    damping = (damping / 3.0).max(1e-12);
                    accepted = true;
                    if decrease < RELATIVE_COST_TOLERANCE {
                        damping = MAX_DAMPING;
                    }
                    break;
                }
                _ => damping *= 4.0,
            }
        }
        if !accepted || damping >= MAX_DAMPING {
            break;
        }
    }
    if !cost.is_finite() {
        return Err(CalibError::NotConverged {
            reason: "the reprojection error is not finite".into(),
        });
    }
    covariance_and_residuals(
        problem,
        &layout,
        reference_from_camera,
        reference_from_target,
        iterations,
    )
}

fn stepped(
    layout: &Layout,
    cameras: &[Pose],
    targets: &[Pose],
    step: &DVector<f64>,
) -> (Vec<Pose>, Vec<Pose>) {
    let delta = |offset: usize| Tangent6::from_iterator(step.rows(offset, 6).iter().copied());
    let cameras = cameras
        .iter()
        .zip(&layout.camera_offset)
        .map(|(pose, offset)| match offset {
            Some(offset) => perturb(pose, &delta(*offset)),
            None => *pose,
        })
        .collect();
    let targets = targets
        .iter()
        .enumerate()
        .map(|(frame, pose)| perturb(pose, &delta(layout.frame_offset(frame))))
        .collect();
    (cameras, targets)
}

/// Huber weight of a residual of norm `error`.
fn huber_weight(error: f64, threshold: f64) -> f64 {
    if error <= threshold {
        1.0
    } else {
        threshold / error
    }
}

/// Huber cost of a residual of norm `error`.
fn huber_cost(error: f64, threshold: f64) -> f64 {
    if error <= threshold {
        error * error
    } else {
        2.0 * threshold * error - threshold * threshold
    }
}

/// The pixel error `observed − predicted` of every point, per frame and
/// view; `None` when a point cannot be projected.
fn residuals(
    problem: &Problem,
    cameras: &[Pose],
    targets: &[Pose],
) -> Option<Vec<Vec<Vec<Vector2<f64>>>>> {
    problem
        .frames
        .iter()
        .zip(targets)
        .map(|(frame, reference_from_target)| {
            frame
                .views
                .iter()
                .map(|view| {
                    let camera_from_target = cameras[view.camera].inverse() * reference_from_target;
                    view.points
                        .iter()
                        .map(|point| {
                            let pixel = problem.models[view.camera]
                                .project(&(camera_from_target * point.point_in_target))?;
                            Some(point.pixel - pixel)
                        })
                        .collect()
                })
                .collect()
        })
        .collect()
}

fn robust_cost(problem: &Problem, cameras: &[Pose], targets: &[Pose]) -> Option<f64> {
    let residuals = residuals(problem, cameras, targets)?;
    let cost = residuals
        .iter()
        .flatten()
        .flatten()
        .map(|residual| huber_cost(residual.norm(), problem.huber_px))
        .sum::<f64>();
    cost.is_finite().then_some(cost)
}

fn add_block(matrix: &mut DMatrix<f64>, row: usize, column: usize, block: &nalgebra::Matrix6<f64>) {
    for r in 0..6 {
        for c in 0..6 {
            matrix[(row + r, column + c)] += block[(r, c)];
        }
    }
}

fn add_vector(vector: &mut DVector<f64>, row: usize, block: &Tangent6) {
    for r in 0..6 {
        vector[row + r] += block[r];
    }
}

fn linearise(
    problem: &Problem,
    layout: &Layout,
    cameras: &[Pose],
    targets: &[Pose],
) -> Option<Linearised> {
    let mut hessian = DMatrix::zeros(layout.size, layout.size);
    let mut gradient = DVector::zeros(layout.size);
    let mut weighted_squares = 0.0;
    let mut residual_count = 0;
    for (frame_index, (frame, reference_from_target)) in
        problem.frames.iter().zip(targets).enumerate()
    {
        let frame_offset = layout.frame_offset(frame_index);
        for view in &frame.views {
            let reference_from_camera = &cameras[view.camera];
            let camera_from_reference = reference_from_camera.inverse();
            let rotation_transposed: Matrix3<f64> = camera_from_reference
                .rotation
                .to_rotation_matrix()
                .into_inner();
            let camera_offset = layout.camera_offset[view.camera];
            for point in &view.points {
                let point_in_reference = reference_from_target * point.point_in_target;
                let point_in_camera: Point3<f64> = camera_from_reference * point_in_reference;
                let (pixel, projection) =
                    problem.models[view.camera].project_with_jacobian(&point_in_camera)?;
                let residual = point.pixel - pixel;
                let weight = huber_weight(residual.norm(), problem.huber_px);
                weighted_squares += weight * residual.norm_squared();
                residual_count += 2;

                let target_jacobian: Matrix2x6<f64> = projection
                    * (rotation_transposed
                        * point_jacobian(reference_from_target, &point.point_in_target));
                hessian_update(
                    &mut hessian,
                    &mut gradient,
                    (frame_offset, &target_jacobian),
                    None,
                    &residual,
                    weight,
                );
                if let Some(camera_offset) = camera_offset {
                    let mut camera_point_jacobian = Matrix3x6::zeros();
                    camera_point_jacobian
                        .fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&(-rotation_transposed));
                    camera_point_jacobian
                        .fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(
                            &(rotation_transposed
                                * skew(
                                    &(point_in_reference.coords
                                        - reference_from_camera.translation.vector),
                                )),
                        );
                    let camera_jacobian: Matrix2x6<f64> = projection * camera_point_jacobian;
                    hessian_update(
                        &mut hessian,
                        &mut gradient,
                        (camera_offset, &camera_jacobian),
                        Some((frame_offset, &target_jacobian)),
                        &residual,
                        weight,
                    );
                }
            }
        }
    }
    Some(Linearised {
        hessian,
        gradient,
        weighted_squares,
        residual_count,
    })
}

/// Adds one point's block `(offset, J)` to the normal equations, and its
/// cross term with `other` (already added on its own).
fn hessian_update(
    hessian: &mut DMatrix<f64>,
    gradient: &mut DVector<f64>,
    (offset, jacobian): (usize, &Matrix2x6<f64>),
    other: Option<(usize, &Matrix2x6<f64>)>,
    residual: &Vector2<f64>,
    weight: f64,
) {
    let weighted = jacobian.transpose() * weight;
    add_block(hessian, offset, offset, &(weighted * jacobian));
    add_vector(gradient, offset, &(weighted * residual));
    if let Some((other_offset, other_jacobian)) = other {
        let cross = weighted * other_jacobian;
        add_block(hessian, offset, other_offset, &cross);
        add_block(hessian, other_offset, offset, &cross.transpose());
    }
}

fn covariance_and_residuals(
    problem: &Problem,
    layout: &Layout,
    reference_from_camera: Vec<Pose>,
    reference_from_target: Vec<Pose>,
    iterations: usize,
) -> Result<Solution, CalibError> {
    let not_converged = |reason: &str| CalibError::NotConverged {
        reason: reason.to_string(),
    };
    let linearised = linearise(
        problem,
        layout,
        &reference_from_camera,
        &reference_from_target,
    )
    .ok_or_else(|| not_converged("a corner lies behind its camera at the solution"))?;
    let redundancy = linearised.residual_count.saturating_sub(layout.size);
    if redundancy == 0 {
        return Err(CalibError::TooFewViews {
            what: "corner coordinates for the adjustment".into(),
            found: linearised.residual_count,
            needed: layout.size + 1,
        });
    }
    let sigma_squared = linearised.weighted_squares / redundancy as f64;
    let cholesky = linearised
        .hessian
        .clone()
        .cholesky()
        .ok_or_else(|| not_converged("the normal equations are singular at the solution"))?;
    let camera_columns = layout.frames_start;
    let mut selector = DMatrix::zeros(layout.size, camera_columns);
    for column in 0..camera_columns {
        selector[(column, column)] = 1.0;
    }
    let inverse_columns = cholesky.solve(&selector);
    let covariances = layout
        .camera_offset
        .iter()
        .map(|offset| match offset {
            Some(offset) => {
                let block: Covariance6 = inverse_columns
                    .fixed_view::<6, 6>(*offset, *offset)
                    .into_owned()
                    * sigma_squared;
                (block + block.transpose()) * 0.5
            }
            None => Covariance6::zeros(),
        })
        .collect::<Vec<_>>();
    let residuals = residuals(problem, &reference_from_camera, &reference_from_target)
        .ok_or_else(|| not_converged("a corner lies behind its camera at the solution"))?;
    Ok(Solution {
        reference_from_camera: reference_from_camera
            .into_iter()
            .zip(covariances)
            .map(|(pose, covariance)| PoseWithCovariance::new(pose, covariance))
            .collect(),
        reference_from_target,
        view_residuals_px: residuals
            .into_iter()
            .map(|frame| {
                frame
                    .into_iter()
                    .map(|view| view.into_iter().map(|residual| residual.norm()).collect())
                    .collect()
            })
            .collect(),
        sigma_px: sigma_squared.sqrt(),
        iterations,
    })
}

/// Iterations of the target-only fit (Gauss–Newton from a close start).
const TARGET_FIT_ITERATIONS: usize = 30;

/// The `reference_from_target` that best fits `views` (camera index, points)
/// with every camera held at `reference_from_camera`, and each view's
/// per-point reprojection errors, px; `None` when a point cannot be projected.
pub(crate) fn fit_target(
    models: &[CameraModel],
    reference_from_camera: &[Pose],
    views: &[(usize, &[charuco::PointObservation])],
    initial: Pose,
    huber_px: f64,
) -> Option<(Pose, Vec<Vec<f64>>)> {
    let errors = |reference_from_target: &Pose| -> Option<Vec<Vec<Vector2<f64>>>> {
        views
            .iter()
            .map(|(camera, points)| {
                let camera_from_target =
                    reference_from_camera[*camera].inverse() * reference_from_target;
                points
                    .iter()
                    .map(|point| {
                        let pixel = models[*camera]
                            .project(&(camera_from_target * point.point_in_target))?;
                        Some(point.pixel - pixel)
                    })
                    .collect()
            })
            .collect()
    };
    let cost = |residuals: &[Vec<Vector2<f64>>]| -> f64 {
        residuals
            .iter()
            .flatten()
            .map(|residual| huber_cost(residual.norm(), huber_px))
            .sum()
    };
    let mut reference_from_target = initial;
    let mut current = cost(&errors(&reference_from_target)?);
    let mut damping = INITIAL_DAMPING;
    for _ in 0..TARGET_FIT_ITERATIONS {
        let mut hessian = nalgebra::Matrix6::<f64>::zeros();
        let mut gradient = Tangent6::zeros();
        for (camera, points) in views {
            let camera_from_reference = reference_from_camera[*camera].inverse();
            let rotation_transposed = camera_from_reference
                .rotation
                .to_rotation_matrix()
                .into_inner();
            for point in points.iter() {
                let point_in_camera =
                    camera_from_reference * (reference_from_target * point.point_in_target);
                let (pixel, projection) =
                    models[*camera].project_with_jacobian(&point_in_camera)?;
                let residual = point.pixel - pixel;
                let weight = huber_weight(residual.norm(), huber_px);
                let jacobian: Matrix2x6<f64> = projection
                    * (rotation_transposed
                        * point_jacobian(&reference_from_target, &point.point_in_target));
                hessian += jacobian.transpose() * jacobian * weight;
                gradient += jacobian.transpose() * residual * weight;
            }
        }
        let mut improved = false;
        while damping < MAX_DAMPING {
            let mut damped = hessian;
            for index in 0..6 {
                damped[(index, index)] += damping * hessian[(index, index)].max(1e-9);
            }
            let Some(step) = damped.cholesky().map(|cholesky| cholesky.solve(&gradient)) else {
                damping *= 10.0;
                continue;
            };
            let candidate = perturb(&reference_from_target, &step);
            match errors(&candidate).map(|residuals| cost(&residuals)) {
                Some(new_cost) if new_cost < current => {
                    improved = (current - new_cost) > RELATIVE_COST_TOLERANCE * current;
                    reference_from_target = candidate;
                    current = new_cost;
                    damping = (damping / 3.0).max(1e-12);
                    break;
                }
                _ => damping *= 4.0,
            }
        }
        if !improved {
            break;
        }
    }
    let residuals = errors(&reference_from_target)?;
    Some((
        reference_from_target,
        residuals
            .into_iter()
            .map(|view| view.into_iter().map(|residual| residual.norm()).collect())
            .collect(),
    ))
}
