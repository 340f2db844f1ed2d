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
/// The same for a target seen through a single marker, and the least
/// corner σ its covariance assumes, px.
const SINGLE_MARKER_AMBIGUITY_RATIO: f64 = 3.0;
const SINGLE_MARKER_SIGMA_FLOOR_PX: f64 = 0.3;
/// Residuals below this (RMS, px) do not decide between the two solutions.
const SINGLE_MARKER_DECISIVE_PX: f64 = 0.1;
/// How many rotation σ apart a single marker's two solutions must be
/// (seen off-axis from the band camera they are ~40σ apart; face-on from
/// afar, noise makes a rival ~10σ off that can reproject 3× worse).
const SINGLE_MARKER_SEPARATION_SIGMAS: f64 = 15.0;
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

/// The pose of a target seen through one marker (four corners), when the
/// image decides between its two planar solutions: the other must reproject
/// [`SINGLE_MARKER_AMBIGUITY_RATIO`] times worse (four corners leave two
/// degrees of freedom to tell them apart, a looser ratio flips; a marker seen
/// face-on from afar is refused). The residual σ̂ of two degrees of freedom
/// says little: the covariance uses at least [`SINGLE_MARKER_SIGMA_FLOOR_PX`].
pub fn solve_single_marker_pose(
    observations: &[PointObservation],
    camera: &CameraModel,
    params: &PoseSolverParams,
) -> Result<PoseEstimate, PoseRejection> {
    let params = PoseSolverParams {
        min_points: 4,
        sigma_floor_px: params.sigma_floor_px.max(SINGLE_MARKER_SIGMA_FLOOR_PX),
    };
    let solutions = refined_solutions(observations, camera, &params)?;
    let Some(&(best_pose, best_cost)) = solutions.first() else {
        return Err(PoseRejection::NotConverged);
    };
    let rival = solutions.get(1).copied();
    if let Some((_, other_cost)) = rival {
        // Costs below the corner noise say nothing about which is right.
        let floor = observations.len() as f64 * SINGLE_MARKER_DECISIVE_PX.powi(2);
        let ratio = (other_cost / best_cost.max(floor)).sqrt();
        if ratio < SINGLE_MARKER_AMBIGUITY_RATIO {
            return Err(PoseRejection::Ambiguous { ratio });
        }
    }
    let estimate = finish(observations, camera, &params, best_pose)?;
    // Seen face-on, the two solutions are tilts the noise itself makes: the
    // rival must be a distinct pose, many rotation σ from the best.
    if let Some((rival_pose, _)) = rival {
        let (_, rotation_sigma) = estimate.camera_from_target.sigmas();
        let separation = rival_pose
            .rotation
            .angle_to(&estimate.camera_from_target.pose.rotation);
        if separation < SINGLE_MARKER_SEPARATION_SIGMAS * rotation_sigma {
            return Err(PoseRejection::Ambiguous {
                ratio: separation / rotation_sigma.max(1e-12),
            });
        }
    }
    Ok(estimate)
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

    /// Accepted single-marker poses over noisy trials (a xorshift normal
    /// generator), and how many were flipped (the board normal > 5° off).
    fn single_marker_trials(
        camera: &CameraModel,
        truth: &Pose,
        marker_centre: Point3<f64>,
        marker_m: f64,
        noise_px: f64,
    ) -> (usize, usize) {
        let l = marker_m / 2.0;
        let corners: Vec<Point3<f64>> = [(-l, l), (l, l), (l, -l), (-l, -l)]
            .iter()
            .map(|(dx, dy)| marker_centre + nalgebra::Vector3::new(*dx, *dy, 0.0))
            .collect();
        let mut state: u64 = 0x2545_f491_4f6c_dd1d;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (mut accepted, mut flipped) = (0, 0);
        for _ in 0..300 {
            let observations: Vec<PointObservation> = corners
                .iter()
                .map(|corner| {
                    let pixel = camera.project(&(truth * corner)).expect("in front");
                    let mut normal = || {
                        noise_px
                            * (-2.0 * uniform().ln()).sqrt()
                            * (std::f64::consts::TAU * uniform()).cos()
                    };
                    PointObservation {
                        point_in_target: *corner,
                        pixel: pixel + nalgebra::Vector2::new(normal(), normal()),
                    }
                })
                .collect();
            if let Ok(estimate) =
                solve_single_marker_pose(&observations, camera, &PoseSolverParams::default())
            {
                accepted += 1;
                let normal_truth = truth.rotation * nalgebra::Vector3::z();
                let normal = estimate.camera_from_target.pose.rotation * nalgebra::Vector3::z();
                if normal_truth.angle(&normal) > 5f64.to_radians() {
                    flipped += 1;
                }
            }
        }
        (accepted, flipped)
    }

    /// A board's one readable marker: seen off-axis from the band camera
    /// (40 mm at a corner of the band board, 0.6 m above it) the image
    /// decides the flip; face-on from 1 m (pitfall 6: OpenCV's single-marker
    /// pose flips in a third of such frames) the pose is refused, never
    /// flipped.
    #[test]
    fn a_single_marker_pose_is_given_only_where_the_image_decides_its_flip() {
        let camera = CameraModel::new(1000.0, 1000.0, 640.0, 480.0, &[]);
        let looking_down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.3);
        let band_view = Pose::from_parts(Translation3::new(0.0, 0.0, 0.6), looking_down);
        let (accepted, flipped) =
            single_marker_trials(&camera, &band_view, Point3::new(0.2, -0.18, 0.0), 0.04, 0.1);
        assert_eq!(flipped, 0);
        assert!(accepted > 250, "{accepted} of 300 accepted");
        let face_on = Pose::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        );
        let (accepted, flipped) =
            single_marker_trials(&camera, &face_on, Point3::origin(), 0.0535, 0.3);
        assert_eq!(flipped, 0, "{flipped} of {accepted} accepted poses flipped");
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
