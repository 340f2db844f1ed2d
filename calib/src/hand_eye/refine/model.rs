//! The measurement model of the joint refinement and its analytic Jacobians.
//!
//! Unknowns: `X = parent_from_camera`, `Y = parent_from_target`, and per
//! view a correction `d_i` of the reported robot pose,
//! `base_from_flange_i = perturb(reported_i, d_i)` with the Gaussian prior
//! `d_i ~ N(0, Σ_robot)` (errors-in-variables: the robot pose is a noisy
//! measurement, not a given). Predicted per view:
//! `camera_from_target_i = X⁻¹ · A_i · Y`, `A_i = camera_parent_from_target_parent`
//! (`base_from_flange⁻¹` eye-in-hand, `base_from_flange` eye-to-hand).
//!
//! Parameter layout: X at 0..6, Y at 6..12, `d_i` at 12 + 6i; X and Y are
//! updated as `perturb(·, Δ)`, the corrections additively.

use charuco::PointObservation;
use geometry::{
    compose_jacobians, inverse_jacobian, perturb, pose_error, skew, so3_left_jacobian,
    so3_left_jacobian_inverse, CameraModel, Pose, Tangent6,
};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Point3, SMatrix, SVector, Vector2, Vector3};

use crate::hand_eye::Mounting;

/// Columns of X and Y in the parameter vector.
pub(super) const CAMERA_COLUMN: usize = 0;
pub(super) const TARGET_COLUMN: usize = 6;

/// What one view measured.
// A calibration has tens of views: unboxed variants cost nothing that matters.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum Observation {
    /// Target points and their pixels.
    Points(Vec<PointObservation>),
    /// A target pose with `whitening = L⁻¹`, `Σ = L Lᵀ` its covariance.
    Pose {
        camera_from_target: Pose,
        whitening: Matrix6<f64>,
    },
}

/// One view of the refinement.
#[derive(Debug, Clone)]
pub(crate) struct ViewModel {
    pub name: String,
    /// As reported by the robot.
    pub base_from_flange: Pose,
    pub observation: Observation,
    /// The view's target pose for the closed forms (given, or solved by PnP).
    pub camera_from_target: Pose,
}

/// Everything the refinement holds fixed.
#[derive(Debug, Clone)]
pub(crate) struct Problem<'a> {
    pub mounting: Mounting,
    pub camera: Option<&'a CameraModel>,
    pub views: Vec<ViewModel>,
    /// `Σ_robot^(-1/2)`, the robot-pose prior's whitening.
    pub robot_whitening: Matrix6<f64>,
    /// When the lens is refined too: its prior.
    pub lens: Option<LensPrior>,
}

/// The lens as calibrated before, with the standard deviation of each of
/// its parameters (fx, fy, cx, cy, k1, k2, p1, p2, k3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LensPrior {
    pub start: [f64; LENS_PARAMETERS],
    pub sigmas: [f64; LENS_PARAMETERS],
}

/// Lens parameters refined: fx, fy, cx, cy, k1, k2, p1, p2, k3.
pub(crate) const LENS_PARAMETERS: usize = 9;

/// The lens parameters of a camera model.
pub(crate) fn lens_of(camera: &CameraModel) -> [f64; LENS_PARAMETERS] {
    let d = camera.distortion();
    [
        camera.fx, camera.fy, camera.cx, camera.cy, d[0], d[1], d[2], d[3], d[4],
    ]
}

/// The camera model of lens parameters.
pub(crate) fn camera_of_lens(lens: &[f64; LENS_PARAMETERS]) -> CameraModel {
    CameraModel::new(lens[0], lens[1], lens[2], lens[3], &lens[4..])
}

impl Problem<'_> {
    pub fn parameter_count(&self) -> usize {
        12 + 6 * self.views.len()
            + if self.lens.is_some() {
                LENS_PARAMETERS
            } else {
                0
            }
    }

    /// The first column of the lens parameters.
    fn lens_column(&self) -> usize {
        12 + 6 * self.views.len()
    }

    /// The camera the state projects with.
    fn camera(&self, state: &State) -> Option<CameraModel> {
        match &state.lens {
            Some(lens) => Some(camera_of_lens(lens)),
            None => self.camera.copied(),
        }
    }
}

/// The unknowns.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct State {
    pub parent_from_camera: Pose,
    pub parent_from_target: Pose,
    pub robot_corrections: Vec<Tangent6>,
    /// The lens, when it is refined.
    pub lens: Option<[f64; LENS_PARAMETERS]>,
}

impl State {
    /// A state at the closed-form transforms with uncorrected robot poses.
    pub fn new(parent_from_camera: Pose, parent_from_target: Pose, views: usize) -> State {
        State {
            parent_from_camera,
            parent_from_target,
            robot_corrections: vec![Tangent6::zeros(); views],
            lens: None,
        }
    }

    /// The state moved by a parameter step.
    pub fn retract(&self, step: &DVector<f64>) -> State {
        let block = |start: usize| Tangent6::from_iterator(step.rows(start, 6).iter().copied());
        State {
            parent_from_camera: perturb(&self.parent_from_camera, &block(CAMERA_COLUMN)),
            parent_from_target: perturb(&self.parent_from_target, &block(TARGET_COLUMN)),
            robot_corrections: self
                .robot_corrections
                .iter()
                .enumerate()
                .map(|(view, correction)| correction + block(view_column(view)))
                .collect(),
            lens: self.lens.map(|lens| {
                let start = view_column(self.robot_corrections.len());
                std::array::from_fn(|i| lens[i] + step[start + i])
            }),
        }
    }

    /// The state without one view.
    pub fn without(&self, view: usize) -> State {
        let mut state = self.clone();
        state.robot_corrections.remove(view);
        state
    }
}

/// The column of view `view`'s robot correction.
pub(super) fn view_column(view: usize) -> usize {
    12 + 6 * view
}

/// The residuals of one view, unweighted.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ViewResiduals {
    /// Predicted minus detected pixel, per point.
    pub pixels: Vec<Vector2<f64>>,
    /// The whitened pose error `L⁻¹ pose_error(measured, predicted)`.
    pub whitened_pose: Option<Tangent6>,
    /// The pose error itself, `(δt, δθ)`.
    pub pose_error: Option<Tangent6>,
    /// The whitened robot correction `Σ_robot^(-1/2) d_i`.
    pub whitened_correction: Tangent6,
}

/// Normal equations of one group of residuals: `Σ wJᵀJ`, `Σ wJᵀr`, `Σ w|r|²`.
#[derive(Debug, Clone)]
pub(super) struct NormalEquations {
    pub information: DMatrix<f64>,
    pub gradient: DVector<f64>,
    pub cost: f64,
}

impl NormalEquations {
    fn new(parameters: usize) -> NormalEquations {
        NormalEquations {
            information: DMatrix::zeros(parameters, parameters),
            gradient: DVector::zeros(parameters),
            cost: 0.0,
        }
    }

    /// Adds one residual whose Jacobian is given as 6-column blocks at
    /// their parameter columns.
    fn add<const R: usize>(
        &mut self,
        blocks: &[(usize, SMatrix<f64, R, 6>)],
        residual: &SVector<f64, R>,
        weight: f64,
    ) {
        self.cost += weight * residual.norm_squared();
        for (row_column, row_block) in blocks {
            let mut gradient = self.gradient.rows_mut(*row_column, 6);
            gradient += row_block.transpose() * residual * weight;
            for (column, column_block) in blocks {
                let product = row_block.transpose() * column_block * weight;
                let mut target = self.information.view_mut((*row_column, *column), (6, 6));
                target += product;
            }
        }
    }
}

impl NormalEquations {
    /// [`NormalEquations::add`] for a pixel residual that also depends on
    /// the lens (a 2 × 9 block at `lens.0`).
    fn add_with_lens(
        &mut self,
        blocks: &[(usize, SMatrix<f64, 2, 6>)],
        lens: (usize, &SMatrix<f64, 2, LENS_PARAMETERS>),
        residual: &SVector<f64, 2>,
        weight: f64,
    ) {
        self.add(blocks, residual, weight);
        let (lens_column, d_lens) = lens;
        let mut gradient = self.gradient.rows_mut(lens_column, LENS_PARAMETERS);
        gradient += d_lens.transpose() * residual * weight;
        let lens_block = d_lens.transpose() * d_lens * weight;
        let mut target = self.information.view_mut(
            (lens_column, lens_column),
            (LENS_PARAMETERS, LENS_PARAMETERS),
        );
        target += lens_block;
        for (column, block) in blocks {
            let cross = d_lens.transpose() * block * weight;
            let mut upper = self
                .information
                .view_mut((lens_column, *column), (LENS_PARAMETERS, 6));
            upper += cross;
            let mut lower = self
                .information
                .view_mut((*column, lens_column), (6, LENS_PARAMETERS));
            lower += cross.transpose();
        }
    }
}

/// How a point's pixel moves with the lens parameters (central differences:
/// the distortion's derivatives are tedious and this runs on few points).
fn lens_jacobian(
    lens: &[f64; LENS_PARAMETERS],
    in_camera: &Point3<f64>,
) -> Option<SMatrix<f64, 2, LENS_PARAMETERS>> {
    const RELATIVE_STEP: f64 = 1e-6;
    let mut jacobian = SMatrix::<f64, 2, LENS_PARAMETERS>::zeros();
    for i in 0..LENS_PARAMETERS {
        let step = RELATIVE_STEP * lens[i].abs().max(1e-3);
        let mut plus = *lens;
        plus[i] += step;
        let mut minus = *lens;
        minus[i] -= step;
        let forward = camera_of_lens(&plus).project(in_camera)?;
        let backward = camera_of_lens(&minus).project(in_camera)?;
        jacobian.set_column(i, &((forward - backward) / (2.0 * step)));
    }
    Some(jacobian)
}

/// The normal equations of the three residual groups, kept apart so that
/// each can be scaled by its own noise level.
#[derive(Debug, Clone)]
pub(super) struct Linearisation {
    pub pixels: NormalEquations,
    pub poses: NormalEquations,
    pub priors: NormalEquations,
    /// The lens prior (empty unless the lens is refined).
    pub lens: NormalEquations,
}

/// The robot pose after correction, and `A = camera_parent_from_target_parent`
/// with the Jacobian of its perturbation with respect to the correction.
fn chain(mounting: Mounting, reported: &Pose, correction: &Tangent6) -> (Pose, Matrix6<f64>) {
    let robot = perturb(reported, correction);
    // robot = perturb(reported, d + Δ) ≈ perturb(robot, (Δt, J_l(dθ) Δθ)).
    let mut correction_jacobian = Matrix6::identity();
    let rotation = Vector3::new(correction[3], correction[4], correction[5]);
    correction_jacobian
        .fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&so3_left_jacobian(&rotation));
    match mounting {
        Mounting::EyeInHand => (
            robot.inverse(),
            inverse_jacobian(&robot) * correction_jacobian,
        ),
        Mounting::EyeToHand => (robot, correction_jacobian),
    }
}

/// `[I, −[v]×]`: how `R p + t` moves under a perturbation, `v = R p`.
fn point_motion(rotated: &Vector3<f64>) -> SMatrix<f64, 3, 6> {
    let mut jacobian = SMatrix::<f64, 3, 6>::zeros();
    jacobian
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    jacobian
        .fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(-skew(rotated)));
    jacobian
}

/// The residuals of one view, or `None` when a point falls outside the
/// camera model's domain (behind the camera, past the distortion's fold).
pub(super) fn view_residuals(
    problem: &Problem,
    state: &State,
    view: usize,
) -> Option<ViewResiduals> {
    let model = &problem.views[view];
    let correction = &state.robot_corrections[view];
    let (a, _) = chain(problem.mounting, &model.base_from_flange, correction);
    let camera_from_target = state.parent_from_camera.inverse() * a * state.parent_from_target;
    let mut residuals = ViewResiduals {
        pixels: Vec::new(),
        whitened_pose: None,
        pose_error: None,
        whitened_correction: problem.robot_whitening * correction,
    };
    match &model.observation {
        Observation::Points(points) => {
            let camera = problem.camera(state)?;
            for point in points {
                let pixel = camera.project(&(camera_from_target * point.point_in_target))?;
                residuals.pixels.push(pixel - point.pixel);
            }
        }
        Observation::Pose {
            camera_from_target: measured,
            whitening,
        } => {
            let error = pose_error(measured, &camera_from_target);
            residuals.whitened_pose = Some(whitening * error);
            residuals.pose_error = Some(error);
        }
    }
    Some(residuals)
}

/// The normal equations at `state`, pixel residuals weighted by `weights`
/// (one per point, per view), or `None` when a point leaves the model's domain.
pub(super) fn linearise(
    problem: &Problem,
    state: &State,
    weights: &[Vec<f64>],
) -> Option<Linearisation> {
    let parameters = problem.parameter_count();
    let mut linearisation = Linearisation {
        pixels: NormalEquations::new(parameters),
        poses: NormalEquations::new(parameters),
        priors: NormalEquations::new(parameters),
        lens: NormalEquations::new(parameters),
    };
    let lens_column = problem.lens_column();
    let x = &state.parent_from_camera;
    let y = &state.parent_from_target;
    let x_rotation_t = x.rotation.to_rotation_matrix().into_inner().transpose();
    for (view, model) in problem.views.iter().enumerate() {
        let correction = &state.robot_corrections[view];
        let (a, a_jacobian) = chain(problem.mounting, &model.base_from_flange, correction);
        let column = view_column(view);
        match &model.observation {
            Observation::Points(points) => {
                let camera = problem.camera(state)?;
                let a_rotation = a.rotation.to_rotation_matrix().into_inner();
                for (point, weight) in points.iter().zip(&weights[view]) {
                    let rotated_in_target_parent = y.rotation * point.point_in_target.coords;
                    let in_target_parent = rotated_in_target_parent + y.translation.vector;
                    let rotated_in_camera_parent = a_rotation * in_target_parent;
                    let in_camera_parent = rotated_in_camera_parent + a.translation.vector;
                    let relative = in_camera_parent - x.translation.vector;
                    let in_camera = Point3::from(x_rotation_t * relative);
                    let (pixel, projection) = camera.project_with_jacobian(&in_camera)?;
                    // ∂q/∂δX: q = Rᵀ(z − t) moves by −Rᵀ δt + Rᵀ [z − t]× δθ.
                    let mut d_camera = SMatrix::<f64, 3, 6>::zeros();
                    d_camera
                        .fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&(-x_rotation_t));
                    d_camera
                        .fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(&(x_rotation_t * skew(&relative)));
                    let d_target =
                        x_rotation_t * a_rotation * point_motion(&rotated_in_target_parent);
                    let d_robot =
                        x_rotation_t * point_motion(&rotated_in_camera_parent) * a_jacobian;
                    let blocks = [
                        (CAMERA_COLUMN, projection * d_camera),
                        (TARGET_COLUMN, projection * d_target),
                        (column, projection * d_robot),
                    ];
                    let residual = pixel - point.pixel;
                    match &state.lens {
                        None => linearisation.pixels.add(&blocks, &residual, *weight),
                        Some(lens) => {
                            let d_lens = lens_jacobian(lens, &in_camera)?;
                            linearisation.pixels.add_with_lens(
                                &blocks,
                                (lens_column, &d_lens),
                                &residual,
                                *weight,
                            );
                        }
                    }
                }
            }
            Observation::Pose {
                camera_from_target: measured,
                whitening,
            } => {
                let x_inverse = x.inverse();
                let target_in_camera_parent = a * y;
                let predicted = x_inverse * target_in_camera_parent;
                let error = pose_error(measured, &predicted);
                // ∂e/∂δP = −diag(I, J_r⁻¹(eθ)), J_r⁻¹(e) = J_l⁻¹(−e).
                let mut d_error = -Matrix6::identity();
                let rotation_error = Vector3::new(error[3], error[4], error[5]);
                d_error
                    .fixed_view_mut::<3, 3>(3, 3)
                    .copy_from(&(-so3_left_jacobian_inverse(&(-rotation_error))));
                let (d_inverse, d_rest) = compose_jacobians(&x_inverse, &target_in_camera_parent);
                let (d_a, d_y) = compose_jacobians(&a, y);
                let whitened = whitening * d_error;
                let blocks = [
                    (CAMERA_COLUMN, whitened * d_inverse * inverse_jacobian(x)),
                    (TARGET_COLUMN, whitened * d_rest * d_y),
                    (column, whitened * d_rest * d_a * a_jacobian),
                ];
                linearisation.poses.add(&blocks, &(whitening * error), 1.0);
            }
        }
        linearisation.priors.add(
            &[(column, problem.robot_whitening)],
            &(problem.robot_whitening * correction),
            1.0,
        );
    }
    if let (Some(prior), Some(lens)) = (&problem.lens, &state.lens) {
        for (i, ((value, start), sigma)) in
            lens.iter().zip(&prior.start).zip(&prior.sigmas).enumerate()
        {
            let whitening = 1.0 / sigma;
            let residual = whitening * (value - start);
            let at = lens_column + i;
            linearisation.lens.cost += residual * residual;
            linearisation.lens.gradient[at] += whitening * residual;
            linearisation.lens.information[(at, at)] += whitening * whitening;
        }
    }
    Some(linearisation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use geometry::PoseWithCovariance;
    use nalgebra::{Point2, Translation3, UnitQuaternion};

    fn pose(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Pose {
        Pose::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    /// A small problem with one point view and one pose view, away from any
    /// solution so that every residual and Jacobian term is exercised.
    fn problem(mounting: Mounting, camera: &CameraModel) -> (Problem<'_>, State) {
        let x = pose(0.05, -0.03, 0.1, 0.1, -0.2, 1.4);
        let y = pose(0.8, 0.2, -0.1, 0.05, 3.0, -0.6);
        let reported = [
            pose(0.5, 0.1, 0.6, 3.0, 0.2, 0.1),
            pose(0.4, -0.1, 0.7, 2.6, -0.3, 0.9),
        ];
        let a = |robot: &Pose| match mounting {
            Mounting::EyeInHand => robot.inverse(),
            Mounting::EyeToHand => *robot,
        };
        let camera_from_target = x.inverse() * a(&reported[0]) * y;
        let points = [(0.0, 0.0), (0.1, 0.0), (0.0, 0.08), (0.12, 0.1)]
            .iter()
            .map(|&(u, v)| {
                let point_in_target = Point3::new(u, v, 0.0);
                let pixel = camera
                    .project(&(camera_from_target * point_in_target))
                    .unwrap_or(Point2::origin());
                PointObservation {
                    point_in_target,
                    pixel: pixel + Vector2::new(0.7, -0.4),
                }
            })
            .collect();
        let measured = PoseWithCovariance::new(
            perturb(
                &(x.inverse() * a(&reported[1]) * y),
                &Tangent6::new(0.01, -0.02, 0.005, 0.03, -0.02, 0.04),
            ),
            Matrix6::identity(),
        );
        let views = vec![
            ViewModel {
                name: "points".into(),
                base_from_flange: reported[0],
                observation: Observation::Points(points),
                camera_from_target,
            },
            ViewModel {
                name: "pose".into(),
                base_from_flange: reported[1],
                camera_from_target: measured.pose,
                observation: Observation::Pose {
                    camera_from_target: measured.pose,
                    whitening: Matrix6::from_diagonal(&Tangent6::new(
                        900.0, 1100.0, 500.0, 2000.0, 3000.0, 1500.0,
                    )),
                },
            },
        ];
        let state = State {
            parent_from_camera: x,
            parent_from_target: y,
            robot_corrections: vec![
                Tangent6::new(1e-3, -2e-3, 5e-4, 2e-3, -1e-3, 3e-3),
                Tangent6::new(-1e-3, 1e-3, 2e-3, -3e-3, 2e-3, 1e-3),
            ],
            lens: None,
        };
        let problem = Problem {
            mounting,
            camera: Some(camera),
            views,
            robot_whitening: Matrix6::from_diagonal(&Tangent6::new(1e4, 1e4, 1e4, 5e3, 5e3, 5e3)),
            lens: None,
        };
        (problem, state)
    }

    /// All residuals stacked: pixels, whitened poses, whitened priors.
    fn stacked(problem: &Problem, state: &State) -> DVector<f64> {
        let mut values = Vec::new();
        for view in 0..problem.views.len() {
            let residuals = view_residuals(problem, state, view).expect("in domain");
            for pixel in &residuals.pixels {
                values.extend_from_slice(pixel.as_slice());
            }
            if let Some(pose) = residuals.whitened_pose {
                values.extend_from_slice(pose.as_slice());
            }
            values.extend_from_slice(residuals.whitened_correction.as_slice());
        }
        if let (Some(prior), Some(lens)) = (&problem.lens, &state.lens) {
            values
                .extend((0..LENS_PARAMETERS).map(|i| (lens[i] - prior.start[i]) / prior.sigmas[i]));
        }
        DVector::from_vec(values)
    }

    #[test]
    fn gradient_and_information_match_finite_differences() {
        let camera = CameraModel::new(1400.0, 1390.0, 960.0, 540.0, &[-0.1, 0.03, 1e-4, -2e-4]);
        for (mounting, refine_lens) in [
            (Mounting::EyeInHand, false),
            (Mounting::EyeToHand, false),
            (Mounting::EyeInHand, true),
            (Mounting::EyeToHand, true),
        ] {
            let (mut problem, mut state) = problem(mounting, &camera);
            if refine_lens {
                let start = lens_of(&camera);
                problem.lens = Some(LensPrior {
                    start,
                    sigmas: [10.0, 10.0, 5.0, 5.0, 0.05, 0.05, 1e-3, 1e-3, 0.05],
                });
                let mut lens = start;
                lens[0] += 3.0;
                lens[4] += 0.01;
                state.lens = Some(lens);
            }
            let parameters = problem.parameter_count();
            let residual = stacked(&problem, &state);
            let step = 1e-7;
            let mut jacobian = DMatrix::zeros(residual.len(), parameters);
            for column in 0..parameters {
                let mut delta = DVector::zeros(parameters);
                delta[column] = step;
                let plus = stacked(&problem, &state.retract(&delta));
                let minus = stacked(&problem, &state.retract(&(-&delta)));
                jacobian.set_column(column, &((plus - minus) / (2.0 * step)));
            }
            let weights = vec![vec![1.0; 4], Vec::new()];
            let linearisation = linearise(&problem, &state, &weights).expect("in domain");
            let information = &linearisation.pixels.information
                + &linearisation.poses.information
                + &linearisation.priors.information
                + &linearisation.lens.information;
            let gradient = &linearisation.pixels.gradient
                + &linearisation.poses.gradient
                + &linearisation.priors.gradient
                + &linearisation.lens.gradient;
            let numeric_information = jacobian.transpose() * &jacobian;
            let numeric_gradient = jacobian.transpose() * &residual;
            let scale = numeric_information.amax();
            assert!(
                (information - &numeric_information).amax() < 1e-5 * scale,
                "{mounting:?}: information"
            );
            assert!(
                (gradient - &numeric_gradient).amax() < 1e-5 * numeric_gradient.amax(),
                "{mounting:?}: gradient"
            );
        }
    }
}
