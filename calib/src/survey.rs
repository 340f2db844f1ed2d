//! The survey of a marker target: every marker's pose in the target frame from
//! views that see several markers at once, by bundle adjustment over all
//! views, then the target frame re-defined as the nominal square fitted to the
//! surveyed centres.

use std::collections::BTreeMap;

use charuco::{solve_pose, solve_pose_candidates, PointObservation, PoseSolverParams};
use geometry::{perturb, rigid_fit, skew, CameraModel, Pose, Tangent6};
use nalgebra::{DMatrix, DVector, Matrix3, Point2, Point3, SMatrix};
use rig::MarkerPlacement;

use crate::CalibError;

/// Levenberg–Marquardt iterations of the bundle adjustment.
const MAX_ITERATIONS: usize = 50;
/// Corners farther than this many RMS residuals (and 1 px) are dropped
/// before the final adjustment.
const OUTLIER_FACTOR: f64 = 5.0;
/// Views needed for a survey worth writing down.
const MIN_VIEWS: usize = 3;

/// One image of the target: the markers seen, corners in pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveyView {
    pub name: String,
    pub markers: Vec<(u32, [Point2<f64>; 4])>,
}

/// What the survey found for one marker.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerSurvey {
    pub placement: MarkerPlacement,
    /// RMS corner residual over all views, px.
    pub residual_px: f64,
    /// Views it was seen in.
    pub views: usize,
    /// Distance of its centre from the nominal one, metres.
    pub shift_m: f64,
    /// Angle between its orientation and the nominal one, radians.
    pub turn_rad: f64,
}

/// The survey.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveyResult {
    pub markers: Vec<MarkerSurvey>,
    pub residual_px: f64,
    pub views_used: usize,
    pub corners_rejected: usize,
}

struct Observation {
    view: usize,
    marker: usize,
    corner_in_marker: Point3<f64>,
    pixel: Point2<f64>,
}

/// The start of a view's pose from the nominal geometry: the unambiguous
/// solution (`true`), or else the best of the planar solutions (`false`).
fn start_pose(points: &[PointObservation], camera: &CameraModel) -> Option<(Pose, bool)> {
    let params = PoseSolverParams::default();
    match solve_pose(points, camera, &params) {
        Ok(estimate) => Some((estimate.camera_from_target.pose, true)),
        Err(_) => solve_pose_candidates(points, camera, &params)
            .ok()?
            .first()
            .map(|(pose, _)| (*pose, false)),
    }
}

/// Surveys the markers `nominal` describes from `views`.
pub fn survey_markers(
    camera: &CameraModel,
    nominal: &[MarkerPlacement],
    views: &[SurveyView],
) -> Result<SurveyResult, CalibError> {
    let index_of: BTreeMap<u32, usize> =
        nominal.iter().enumerate().map(|(i, p)| (p.id, i)).collect();
    let corners_in_marker: Vec<[Point3<f64>; 4]> = nominal
        .iter()
        .map(|p| marker_corners(p.marker_length_m))
        .collect();

    // Views seeing at least two markers, each started from the nominal geometry.
    let mut camera_from_target = Vec::new();
    let mut observations = Vec::new();
    let mut uncertain_views = Vec::new();
    for view in views {
        let seen: Vec<(usize, &[Point2<f64>; 4])> = view
            .markers
            .iter()
            .filter_map(|(id, corners)| index_of.get(id).map(|&index| (index, corners)))
            .collect();
        if seen.len() < 2 {
            continue;
        }
        let start: Vec<PointObservation> =
            seen.iter()
                .flat_map(|(index, corners)| {
                    let placement = &nominal[*index];
                    corners_in_marker[*index].iter().zip(corners.iter()).map(
                        move |(corner, pixel)| PointObservation {
                            point_in_target: placement.target_from_marker * corner,
                            pixel: *pixel,
                        },
                    )
                })
                .collect();
        // Markers stuck down centimetres off a small square can leave the
        // nominal pose ambiguous: the better solution starts the view, and
        // the surveyed geometry decides it again below.
        let Some((start_pose, certain)) = start_pose(&start, camera) else {
            continue;
        };
        let view_index = camera_from_target.len();
        camera_from_target.push(start_pose);
        if !certain {
            uncertain_views.push(view_index);
        }
        for (index, corners) in seen {
            for (corner, pixel) in corners_in_marker[index].iter().zip(corners.iter()) {
                observations.push(Observation {
                    view: view_index,
                    marker: index,
                    corner_in_marker: *corner,
                    pixel: *pixel,
                });
            }
        }
    }
    if camera_from_target.len() < MIN_VIEWS {
        return Err(CalibError::TooFewViews {
            what: "views with two or more markers of the target".into(),
            found: camera_from_target.len(),
            needed: MIN_VIEWS,
        });
    }
    let mut views_of_marker = vec![0usize; nominal.len()];
    for observation in &observations {
        views_of_marker[observation.marker] += 1;
    }
    if let Some(missing) = views_of_marker.iter().position(|count| *count == 0) {
        return Err(CalibError::MarkerNotConnected {
            id: nominal[missing].id,
        });
    }
    // The gauge: the best-seen marker stays put during the adjustment.
    let gauge = views_of_marker
        .iter()
        .enumerate()
        .max_by_key(|(_, count)| **count)
        .map(|(index, _)| index)
        .unwrap_or_default();
    let mut target_from_marker: Vec<Pose> = nominal.iter().map(|p| p.target_from_marker).collect();

    adjust(
        camera,
        &observations,
        &mut camera_from_target,
        &mut target_from_marker,
        gauge,
    )?;
    if !uncertain_views.is_empty() {
        // Each uncertain view solved again on the surveyed geometry: kept
        // (its pose replaced) where that is unambiguous, else dropped.
        let mut dropped = Vec::new();
        for &view in &uncertain_views {
            let points: Vec<PointObservation> = observations
                .iter()
                .filter(|o| o.view == view)
                .map(|o| PointObservation {
                    point_in_target: target_from_marker[o.marker] * o.corner_in_marker,
                    pixel: o.pixel,
                })
                .collect();
            match solve_pose(&points, camera, &PoseSolverParams::default()) {
                Ok(estimate) => camera_from_target[view] = estimate.camera_from_target.pose,
                Err(_) => dropped.push(view),
            }
        }
        observations.retain(|o| !dropped.contains(&o.view));
        if camera_from_target.len() - dropped.len() < MIN_VIEWS {
            return Err(CalibError::TooFewViews {
                what: "views with two or more markers of the target and an unambiguous pose".into(),
                found: camera_from_target.len() - dropped.len(),
                needed: MIN_VIEWS,
            });
        }
        adjust(
            camera,
            &observations,
            &mut camera_from_target,
            &mut target_from_marker,
            gauge,
        )?;
    }
    let rms = rms_residual(
        camera,
        &observations,
        &camera_from_target,
        &target_from_marker,
    );
    let limit = (OUTLIER_FACTOR * rms).max(1.0);
    let before = observations.len();
    observations.retain(|o| {
        residual(camera, o, &camera_from_target, &target_from_marker).is_some_and(|r| r <= limit)
    });
    let corners_rejected = before - observations.len();
    if corners_rejected > 0 {
        adjust(
            camera,
            &observations,
            &mut camera_from_target,
            &mut target_from_marker,
            gauge,
        )?;
    }

    // Re-define the frame: the nominal square fitted to the surveyed centres.
    let centre = |pose: &Pose| pose * Point3::origin();
    let surveyed: Vec<Point3<f64>> = target_from_marker.iter().map(centre).collect();
    let nominal_centres: Vec<Point3<f64>> = nominal
        .iter()
        .map(|p| centre(&p.target_from_marker))
        .collect();
    let Some(nominal_from_surveyed) = rigid_fit(&surveyed, &nominal_centres) else {
        return Err(CalibError::NotConverged {
            reason: "surveyed marker centres are degenerate".into(),
        });
    };
    let mut markers = Vec::new();
    for (index, placement) in nominal.iter().enumerate() {
        let pose = nominal_from_surveyed * target_from_marker[index];
        let own: Vec<&Observation> = observations.iter().filter(|o| o.marker == index).collect();
        let sum: f64 = own
            .iter()
            .filter_map(|o| residual(camera, o, &camera_from_target, &target_from_marker))
            .map(|r| r * r)
            .sum();
        markers.push(MarkerSurvey {
            placement: MarkerPlacement {
                target_from_marker: pose,
                ..placement.clone()
            },
            residual_px: (sum / own.len().max(1) as f64).sqrt(),
            views: own
                .iter()
                .map(|o| o.view)
                .collect::<std::collections::BTreeSet<_>>()
                .len(),
            shift_m: (centre(&pose) - centre(&placement.target_from_marker)).norm(),
            turn_rad: pose
                .rotation
                .angle_to(&placement.target_from_marker.rotation),
        });
    }
    Ok(SurveyResult {
        markers,
        residual_px: rms_residual(
            camera,
            &observations,
            &camera_from_target,
            &target_from_marker,
        ),
        views_used: camera_from_target.len(),
        corners_rejected,
    })
}

fn marker_corners(length_m: f64) -> [Point3<f64>; 4] {
    let half = length_m / 2.0;
    [
        Point3::new(-half, half, 0.0),
        Point3::new(half, half, 0.0),
        Point3::new(half, -half, 0.0),
        Point3::new(-half, -half, 0.0),
    ]
}

fn residual(
    camera: &CameraModel,
    o: &Observation,
    views: &[Pose],
    markers: &[Pose],
) -> Option<f64> {
    let point = views[o.view] * (markers[o.marker] * o.corner_in_marker);
    camera.project(&point).map(|pixel| (pixel - o.pixel).norm())
}

fn rms_residual(
    camera: &CameraModel,
    observations: &[Observation],
    views: &[Pose],
    markers: &[Pose],
) -> f64 {
    let sum: f64 = observations
        .iter()
        .map(|o| residual(camera, o, views, markers).unwrap_or(1e3).powi(2))
        .sum();
    (sum / observations.len().max(1) as f64).sqrt()
}

/// Parameter layout: six per view, then six per marker except the gauge.
struct Layout {
    views: usize,
    gauge: usize,
}

impl Layout {
    fn view(&self, view: usize) -> usize {
        6 * view
    }
    fn marker(&self, marker: usize) -> Option<usize> {
        match marker.cmp(&self.gauge) {
            std::cmp::Ordering::Equal => None,
            std::cmp::Ordering::Less => Some(6 * (self.views + marker)),
            std::cmp::Ordering::Greater => Some(6 * (self.views + marker - 1)),
        }
    }
}

/// Levenberg–Marquardt over all view and marker poses (dense normal
/// equations: a survey has tens of views and a handful of markers).
fn adjust(
    camera: &CameraModel,
    observations: &[Observation],
    views: &mut [Pose],
    markers: &mut [Pose],
    gauge: usize,
) -> Result<(), CalibError> {
    let layout = Layout {
        views: views.len(),
        gauge,
    };
    let parameters = 6 * (views.len() + markers.len() - 1);
    let mut damping = 1e-3;
    let mut cost = cost_of(camera, observations, views, markers);
    for _ in 0..MAX_ITERATIONS {
        let mut normal = DMatrix::<f64>::zeros(parameters, parameters);
        let mut gradient = DVector::<f64>::zeros(parameters);
        for o in observations {
            let marker_pose = markers[o.marker];
            let view_pose = views[o.view];
            let in_target_rotated = marker_pose.rotation * o.corner_in_marker.coords;
            let in_target = in_target_rotated + marker_pose.translation.vector;
            let rotated = view_pose.rotation * in_target;
            let in_camera = Point3::from(rotated + view_pose.translation.vector);
            let Some((pixel, projection)) = camera.project_with_jacobian(&in_camera) else {
                return Err(CalibError::NotConverged {
                    reason: "a corner fell behind the camera".into(),
                });
            };
            let error = pixel - o.pixel;
            let mut view_jacobian = SMatrix::<f64, 3, 6>::zeros();
            view_jacobian
                .fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            view_jacobian
                .fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(-skew(&rotated)));
            let view_rotation = view_pose.rotation.to_rotation_matrix().into_inner();
            let mut marker_jacobian = SMatrix::<f64, 3, 6>::zeros();
            marker_jacobian
                .fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&view_rotation);
            marker_jacobian
                .fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(-view_rotation * skew(&in_target_rotated)));
            let blocks = [
                (Some(layout.view(o.view)), projection * view_jacobian),
                (layout.marker(o.marker), projection * marker_jacobian),
            ];
            for (row_start, row_block) in &blocks {
                let Some(row_start) = row_start else { continue };
                let contribution = row_block.transpose() * error;
                for i in 0..6 {
                    gradient[row_start + i] += contribution[i];
                }
                for (column_start, column_block) in &blocks {
                    let Some(column_start) = column_start else {
                        continue;
                    };
                    let product = row_block.transpose() * column_block;
                    for i in 0..6 {
                        for j in 0..6 {
                            normal[(row_start + i, column_start + j)] += product[(i, j)];
                        }
                    }
                }
            }
        }
        let mut improved = false;
        while damping < 1e10 {
            let mut damped = normal.clone();
            for i in 0..parameters {
                damped[(i, i)] *= 1.0 + damping;
                damped[(i, i)] += 1e-12;
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&(-&gradient))) else {
                damping *= 10.0;
                continue;
            };
            let new_views: Vec<Pose> = views
                .iter()
                .enumerate()
                .map(|(v, pose)| {
                    perturb(
                        pose,
                        &Tangent6::from_iterator(step.rows(layout.view(v), 6).iter().copied()),
                    )
                })
                .collect();
            let new_markers: Vec<Pose> = markers
                .iter()
                .enumerate()
                .map(|(m, pose)| match layout.marker(m) {
                    Some(start) => perturb(
                        pose,
                        &Tangent6::from_iterator(step.rows(start, 6).iter().copied()),
                    ),
                    None => *pose,
                })
                .collect();
            let new_cost = cost_of(camera, observations, &new_views, &new_markers);
            if new_cost < cost {
                let relative = (cost - new_cost) / cost.max(1e-300);
                views.copy_from_slice(&new_views);
                markers.copy_from_slice(&new_markers);
                cost = new_cost;
                damping = (damping * 0.3).max(1e-9);
                improved = relative > 1e-12;
                break;
            }
            damping *= 10.0;
        }
        if !improved {
            break;
        }
    }
    if cost.is_finite() {
        Ok(())
    } else {
        Err(CalibError::NotConverged {
            reason: "non-finite residuals".into(),
        })
    }
}

fn cost_of(
    camera: &CameraModel,
    observations: &[Observation],
    views: &[Pose],
    markers: &[Pose],
) -> f64 {
    observations
        .iter()
        .map(|o| residual(camera, o, views, markers).map_or(f64::INFINITY, |r| r * r))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn recovers_misplaced_markers_from_noisy_views() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let camera = CameraModel::new(1400.0, 1400.0, 960.0, 540.0, &[-0.05, 0.01, 0.0, 0.0, 0.0]);
        let nominal = rig::square_placements([0, 1, 2, 3], 0.14, 0.5);
        // The true markers: moved by up to 6 mm and turned by up to 4°, then
        // expressed in the nominal square's best-fitting frame.
        let mut truth: Vec<MarkerPlacement> = nominal
            .iter()
            .map(|p| MarkerPlacement {
                target_from_marker: Pose::from_parts(
                    Translation3::new(
                        rng.gen_range(-0.006..0.006),
                        rng.gen_range(-0.006..0.006),
                        rng.gen_range(-0.001..0.001),
                    ),
                    UnitQuaternion::from_euler_angles(
                        rng.gen_range(-0.02..0.02),
                        rng.gen_range(-0.02..0.02),
                        rng.gen_range(-0.07..0.07),
                    ),
                ) * p.target_from_marker,
                ..p.clone()
            })
            .collect();
        let centres = |ps: &[MarkerPlacement]| {
            ps.iter()
                .map(|p| p.target_from_marker * Point3::origin())
                .collect::<Vec<_>>()
        };
        let fit = rigid_fit(&centres(&truth), &centres(&nominal)).expect("fit");
        for p in &mut truth {
            p.target_from_marker = fit * p.target_from_marker;
        }
        let noise = Normal::new(0.0, 0.1).expect("normal");
        let mut views = Vec::new();
        for v in 0..12 {
            let camera_from_target = Pose::from_parts(
                Translation3::new(
                    rng.gen_range(-0.2..0.2),
                    rng.gen_range(-0.1..0.1),
                    rng.gen_range(1.0..1.6),
                ),
                UnitQuaternion::from_euler_angles(
                    std::f64::consts::PI + rng.gen_range(-0.6..0.6),
                    rng.gen_range(-0.5..0.5),
                    rng.gen_range(-3.0..3.0),
                ),
            );
            let seen: Vec<&MarkerPlacement> = truth.iter().filter(|_| rng.gen_bool(0.9)).collect();
            let markers = seen
                .into_iter()
                .map(|p| {
                    let corners = marker_corners(p.marker_length_m).map(|c| {
                        let pixel = camera
                            .project(&(camera_from_target * (p.target_from_marker * c)))
                            .expect("front");
                        Point2::new(
                            pixel.x + noise.sample(&mut rng),
                            pixel.y + noise.sample(&mut rng),
                        )
                    });
                    (p.id, corners)
                })
                .collect();
            views.push(SurveyView {
                name: format!("view {v}"),
                markers,
            });
        }
        let result = survey_markers(&camera, &nominal, &views).expect("surveys");
        assert!(result.residual_px < 0.15, "rms {}", result.residual_px);
        for (found, true_placement) in result.markers.iter().zip(&truth) {
            let error = geometry::translation_error_m(
                &true_placement.target_from_marker,
                &found.placement.target_from_marker,
            );
            let turn = geometry::rotation_error_rad(
                &true_placement.target_from_marker,
                &found.placement.target_from_marker,
            );
            assert!(
                error < 0.5e-3,
                "marker {}: {:.3} mm",
                found.placement.id,
                error * 1e3
            );
            assert!(
                turn < 0.1f64.to_radians(),
                "marker {}: {:.3}°",
                found.placement.id,
                turn.to_degrees()
            );
            assert!(found.shift_m > 0.0);
        }
    }

    #[test]
    fn refuses_a_survey_without_enough_views() {
        let camera = CameraModel::new(1400.0, 1400.0, 960.0, 540.0, &[]);
        let nominal = rig::square_placements([0, 1, 2, 3], 0.14, 0.5);
        assert!(matches!(
            survey_markers(&camera, &nominal, &[]),
            Err(CalibError::TooFewViews { .. })
        ));
    }
}
