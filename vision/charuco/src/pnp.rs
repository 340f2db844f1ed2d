//! Joint pose of one target from all its observed points: robust
//! initialisation (IPPE, both planar solutions), Levenberg–Marquardt
//! refinement in the contract's perturbation convention, outlier removal,
//! rejection of ambiguous and degenerate solutions, and the covariance
//! Σ = σ̂² (JᵀJ)⁻¹.

use geometry::{perturb, skew, CameraModel, Covariance6, Pose, PoseWithCovariance, Tangent6};
use nalgebra::{Matrix3, Matrix6, Point2, Point3, SMatrix};

use crate::cv_adapter::solve_pnp_candidates;

/// Levenberg–Marquardt iterations; the solution converges in 3–6 from IPPE.
const MAX_ITERATIONS: usize = 30;
/// The second-best solution must reproject this much worse than the best,
/// else the target's pose is ambiguous (a planar "flip").
const AMBIGUITY_RATIO: f64 = 1.5;
/// Two solutions closer than this are the same solution, radians.
const SAME_SOLUTION_RAD: f64 = 0.02;
/// A point is an outlier beyond this many median residuals (about 4σ for
/// Gaussian corner noise) and beyond `MIN_OUTLIER_PX`.
const OUTLIER_MEDIANS: f64 = 3.5;
const MIN_OUTLIER_PX: f64 = 0.5;
/// A pose whose rotation is this uncertain (1σ, rad) is degenerate.
const MAX_ROTATION_SIGMA_RAD: f64 = 0.05;

/// One point of a target and where it was seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointObservation {
    pub point_in_target: Point3<f64>,
    pub pixel: Point2<f64>,
}

/// Tuning of the pose solver.
#[derive(Debug, Clone, Copy)]
pub struct PoseSolverParams {
    /// Fewest points accepted.
    pub min_points: usize,
    /// Lower bound of the residual σ̂ used in the covariance, px: below it the
    /// residuals say more about luck than about the corner noise.
    pub sigma_floor_px: f64,
}

impl Default for PoseSolverParams {
    fn default() -> Self {
        PoseSolverParams {
            min_points: 6,
            sigma_floor_px: 0.02,
        }
    }
}

/// A solved `camera_from_target`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEstimate {
    pub camera_from_target: PoseWithCovariance,
    /// RMS reprojection residual of the inliers, px.
    pub residual_px: f64,
    /// Residual σ̂ per coordinate used for the covariance, px.
    pub sigma_px: f64,
    pub inliers: usize,
    pub outliers: usize,
}

/// Why a target got no pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseRejection {
    #[error("only {found} points, {needed} needed")]
    TooFewPoints { found: usize, needed: usize },
    #[error("points are degenerate ({reason})")]
    Degenerate { reason: String },
    #[error("ambiguous: the other solution reprojects only {ratio:.2}× worse")]
    Ambiguous { ratio: f64 },
    #[error("pose did not converge")]
    NotConverged,
    #[error("initialisation failed: {message}")]
    Initialisation { message: String },
}

/// Solves `camera_from_target` from all observations of one target.
pub fn solve_pose(
    observations: &[PointObservation],
    camera: &CameraModel,
    params: &PoseSolverParams,
) -> Result<PoseEstimate, PoseRejection> {
    let solutions = refined_solutions(observations, camera, params)?;
    let Some(&(best_pose, best_cost)) = solutions.first() else {
        return Err(PoseRejection::NotConverged);
    };
    if let Some(&(_, other_cost)) = solutions.get(1) {
        let ratio = (other_cost / best_cost.max(1e-12)).sqrt();
        if ratio < AMBIGUITY_RATIO {
            return Err(PoseRejection::Ambiguous { ratio });
        }
    }
    finish(observations, camera, params, best_pose)
}

/// Every distinct refined solution from the robust initialisation with its
/// RMS reprojection residual (px), best first, without the ambiguity test:
/// for a predictor that a later, denser measurement will arbitrate (the
/// ChArUco corners of a board).
pub fn solve_pose_candidates(
    observations: &[PointObservation],
    camera: &CameraModel,
    params: &PoseSolverParams,
) -> Result<Vec<(Pose, f64)>, PoseRejection> {
    let solutions = refined_solutions(observations, camera, params)?;
    if solutions.is_empty() {
        return Err(PoseRejection::NotConverged);
    }
    let count = observations.len() as f64;
    Ok(solutions
        .into_iter()
        .map(|(pose, cost)| (pose, (cost / count).sqrt()))
        .collect())
}

/// IPPE (both planar solutions) or SQPnP starts, each refined by
/// Levenberg–Marquardt: the distinct solutions with their Σ r², best first.
fn refined_solutions(
    observations: &[PointObservation],
    camera: &CameraModel,
    params: &PoseSolverParams,
) -> Result<Vec<(Pose, f64)>, PoseRejection> {
    if observations.len() < params.min_points {
        return Err(PoseRejection::TooFewPoints {
            found: observations.len(),
            needed: params.min_points,
        });
    }
    let points: Vec<Point3<f64>> = observations.iter().map(|o| o.point_in_target).collect();
    let pixels: Vec<Point2<f64>> = observations.iter().map(|o| o.pixel).collect();
    let planar = check_spread(&points)?;
    let starts = solve_pnp_candidates(&points, &pixels, camera, planar).map_err(|error| {
        PoseRejection::Initialisation {
            message: error.to_string(),
        }
    })?;
    let mut solutions: Vec<(Pose, f64)> = starts
        .iter()
        .filter_map(|start| refine(observations, camera, start))
        .collect();
    solutions.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut distinct: Vec<(Pose, f64)> = Vec::new();
    for (pose, cost) in solutions {
        if distinct
            .iter()
            .all(|(kept, _)| kept.rotation.angle_to(&pose.rotation) > SAME_SOLUTION_RAD)
        {
            distinct.push((pose, cost));
        }
    }
    Ok(distinct)
}

/// Removes outliers, re-refines, and computes the covariance.
fn finish(
    observations: &[PointObservation],
    camera: &CameraModel,
    params: &PoseSolverParams,
    start: Pose,
) -> Result<PoseEstimate, PoseRejection> {
    let residuals = residual_norms(observations, camera, &start);
    // The median residual, not the RMS: a few gross outliers inflate the RMS
    // until they no longer look like outliers.
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let limit = (OUTLIER_MEDIANS * median).max(MIN_OUTLIER_PX);
    let inliers: Vec<PointObservation> = observations
        .iter()
        .zip(&residuals)
        .filter(|(_, residual)| **residual <= limit)
        .map(|(observation, _)| *observation)
        .collect();
    let outliers = observations.len() - inliers.len();
    if inliers.len() < params.min_points {
        return Err(PoseRejection::TooFewPoints {
            found: inliers.len(),
            needed: params.min_points,
        });
    }
    let pose = if outliers > 0 {
        refine(&inliers, camera, &start)
            .ok_or(PoseRejection::NotConverged)?
            .0
    } else {
        start
    };
    let (information, sum_squares) =
        normal_matrix(&inliers, camera, &pose).ok_or(PoseRejection::NotConverged)?;
    let dof = (2 * inliers.len()).saturating_sub(6).max(1) as f64;
    let sigma_px = (sum_squares / dof).sqrt().max(params.sigma_floor_px);
    let Some(inverse) = information.try_inverse() else {
        return Err(PoseRejection::Degenerate {
            reason: "singular normal matrix".into(),
        });
    };
    let covariance: Covariance6 = inverse * (sigma_px * sigma_px);
    let rotation_sigma = (covariance[(3, 3)] + covariance[(4, 4)] + covariance[(5, 5)]).sqrt();
    if !rotation_sigma.is_finite() || rotation_sigma > MAX_ROTATION_SIGMA_RAD {
        return Err(PoseRejection::Degenerate {
            reason: format!("rotation uncertainty {:.1}°", rotation_sigma.to_degrees()),
        });
    }
    Ok(PoseEstimate {
        camera_from_target: PoseWithCovariance::new(
            pose,
            (covariance + covariance.transpose()) * 0.5,
        ),
        residual_px: (sum_squares / inliers.len() as f64).sqrt(),
        sigma_px,
        inliers: inliers.len(),
        outliers,
    })
}

/// Planar (within 0.1 % of its extent) or not; rejects collinear points.
fn check_spread(points: &[Point3<f64>]) -> Result<bool, PoseRejection> {
    let count = points.len() as f64;
    let centroid = points
        .iter()
        .fold(nalgebra::Vector3::zeros(), |s, p| s + p.coords)
        / count;
    let mut scatter = Matrix3::zeros();
    for point in points {
        let d = point.coords - centroid;
        scatter += d * d.transpose();
    }
    let mut spreads: Vec<f64> = scatter
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .map(|v| v.max(0.0).sqrt())
        .collect();
    spreads.sort_by(|a, b| b.total_cmp(a));
    if spreads[0] <= 0.0 || spreads[1] < 0.05 * spreads[0] {
        return Err(PoseRejection::Degenerate {
            reason: "points are (nearly) collinear".into(),
        });
    }
    Ok(spreads[2] < 1e-3 * spreads[0])
}

fn residual_norms(
    observations: &[PointObservation],
    camera: &CameraModel,
    pose: &Pose,
) -> Vec<f64> {
    observations
        .iter()
        .map(|o| {
            camera
                .project(&(pose * o.point_in_target))
                .map_or(f64::INFINITY, |pixel| (pixel - o.pixel).norm())
        })
        .collect()
}

/// JᵀJ and the sum of squared residuals at `pose`, or `None` when a point is
/// behind the camera.
fn normal_matrix(
    observations: &[PointObservation],
    camera: &CameraModel,
    pose: &Pose,
) -> Option<(Matrix6<f64>, f64)> {
    let (normal, _, cost) = linearise(observations, camera, pose)?;
    Some((normal, cost))
}

/// JᵀJ, Jᵀr and Σ r² for the perturbation `t + δt`, `exp(δθ) R`.
fn linearise(
    observations: &[PointObservation],
    camera: &CameraModel,
    pose: &Pose,
) -> Option<(Matrix6<f64>, Tangent6, f64)> {
    let mut normal = Matrix6::zeros();
    let mut gradient = Tangent6::zeros();
    let mut cost = 0.0;
    for observation in observations {
        let rotated = pose.rotation * observation.point_in_target.coords;
        let point_in_camera = Point3::from(rotated + pose.translation.vector);
        let (pixel, projection_jacobian) = camera.project_with_jacobian(&point_in_camera)?;
        let residual = pixel - observation.pixel;
        let mut point_jacobian = SMatrix::<f64, 3, 6>::zeros();
        point_jacobian
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        point_jacobian
            .fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-skew(&rotated)));
        let jacobian = projection_jacobian * point_jacobian;
        normal += jacobian.transpose() * jacobian;
        gradient += jacobian.transpose() * residual;
        cost += residual.norm_squared();
    }
    Some((normal, gradient, cost))
}

/// Levenberg–Marquardt from `start`; the pose and its cost Σ r².
fn refine(
    observations: &[PointObservation],
    camera: &CameraModel,
    start: &Pose,
) -> Option<(Pose, f64)> {
    let mut pose = *start;
    let (mut normal, mut gradient, mut cost) = linearise(observations, camera, &pose)?;
    let mut damping = 1e-3;
    for _ in 0..MAX_ITERATIONS {
        let mut damped = normal;
        for i in 0..6 {
            damped[(i, i)] *= 1.0 + damping;
        }
        let Some(step) = damped.cholesky().map(|c| c.solve(&(-gradient))) else {
            damping *= 10.0;
            continue;
        };
        let candidate = perturb(&pose, &step);
        match linearise(observations, camera, &candidate) {
            Some((new_normal, new_gradient, new_cost)) if new_cost <= cost => {
                let improvement = cost - new_cost;
                pose = candidate;
                normal = new_normal;
                gradient = new_gradient;
                cost = new_cost;
                damping = (damping * 0.3).max(1e-9);
                if step.norm() < 1e-10 || improvement < 1e-12 * cost.max(1e-12) {
                    break;
                }
            }
            _ => {
                damping *= 10.0;
                if damping > 1e8 {
                    break;
                }
            }
        }
    }
    cost.is_finite().then_some((pose, cost))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn square_target_points(side: f64, marker: f64) -> Vec<Point3<f64>> {
        let h = side / 2.0;
        let l = marker / 2.0;
        let mut points = Vec::new();
        for (cx, cy) in [(h, h), (-h, h), (-h, -h), (h, -h)] {
            for (dx, dy) in [(-l, l), (l, l), (l, -l), (-l, -l)] {
                points.push(Point3::new(cx + dx, cy + dy, 0.0));
            }
        }
        points
    }

    #[test]
    fn recovers_exact_pose_of_a_marker_square_from_noise_free_corners() {
        let camera = CameraModel::new(1400.0, 1400.0, 960.0, 540.0, &[-0.1, 0.03, 0.0, 0.0, 0.0]);
        let truth = Pose::from_parts(
            Translation3::new(0.1, -0.05, 1.5),
            UnitQuaternion::from_euler_angles(2.6, 0.2, 0.4),
        );
        let observations: Vec<PointObservation> = square_target_points(0.5, 0.14)
            .into_iter()
            .map(|point| PointObservation {
                point_in_target: point,
                pixel: camera.project(&(truth * point)).expect("in front"),
            })
            .collect();
        let estimate =
            solve_pose(&observations, &camera, &PoseSolverParams::default()).expect("solves");
        let pose = estimate.camera_from_target.pose;
        assert!(geometry::translation_error_m(&truth, &pose) < 1e-9);
        assert!(geometry::rotation_error_rad(&truth, &pose) < 1e-9);
        assert_eq!(
            estimate.sigma_px,
            PoseSolverParams::default().sigma_floor_px,
            "noise-free residuals hit the floor"
        );
    }

    #[test]
    fn rejects_collinear_points() {
        let camera = CameraModel::new(1000.0, 1000.0, 500.0, 500.0, &[]);
        let observations: Vec<PointObservation> = (0..8)
            .map(|i| PointObservation {
                point_in_target: Point3::new(f64::from(i) * 0.03, 0.0, 0.0),
                pixel: Point2::new(400.0 + f64::from(i) * 20.0, 500.0),
            })
            .collect();
        assert!(matches!(
            solve_pose(&observations, &camera, &PoseSolverParams::default()),
            Err(PoseRejection::Degenerate { .. })
        ));
    }
}
