//! Per-view PnP, the camera graph, and the initial camera and target poses.

use charuco::{solve_pose, PointObservation, PoseSolverParams};
use geometry::{CameraModel, Pose};
use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};

use super::{RejectedView, SyncedFrame};
use crate::CalibError;

/// Scales that weigh rotation against translation when the medoid of a
/// set of relative poses is chosen: one degree counts as much as 1 cm.
const MEDOID_ROTATION_SCALE_RAD: f64 = 0.017_453_292_519_943_295;
const MEDOID_TRANSLATION_SCALE_M: f64 = 0.01;
/// A relative pose further than this many median deviations from the
/// medoid stays out of the average (and never below the floors: one PnP
/// pose of a small board is that uncertain in depth).
const AVERAGE_GATE_MEDIANS: f64 = 3.0;
const AVERAGE_GATE_FLOOR_RAD: f64 = 0.008_726_646_259_971_648;
const AVERAGE_GATE_FLOOR_M: f64 = 0.005;
/// Fewest corners of a view that joins the adjustment without a PnP pose of
/// its own (its frame's target pose comes from the other cameras).
pub(crate) const MIN_ADJUSTED_POINTS: usize = 4;

/// One camera's view, with its own PnP pose when it has enough points.
#[derive(Debug, Clone)]
pub(crate) struct SolvedView {
    pub camera: usize,
    pub points: Vec<PointObservation>,
    pub camera_from_target: Option<Pose>,
}

/// A frame seen by at least two cameras, at least one with a PnP pose.
#[derive(Debug, Clone)]
pub(crate) struct SolvedFrame {
    pub name: String,
    pub views: Vec<SolvedView>,
}

pub(crate) struct Solved {
    pub frames: Vec<SolvedFrame>,
    pub rejected: Vec<RejectedView>,
    pub unshared_frames: usize,
}

/// PnP of every view. A view too sparse or degenerate for PnP still joins
/// the adjustment with [`MIN_ADJUSTED_POINTS`]; frames with fewer than two
/// views or no posed one are counted, not used.
pub(crate) fn solve_views(
    frames: &[SyncedFrame],
    names: &[&str],
    models: &[CameraModel],
    solver: &PoseSolverParams,
) -> Solved {
    let mut solved = Solved {
        frames: Vec::new(),
        rejected: Vec::new(),
        unshared_frames: 0,
    };
    for frame in frames {
        let mut views = Vec::new();
        for view in &frame.views {
            let Some(camera) = names.iter().position(|name| *name == view.camera) else {
                continue;
            };
            if view.points.is_empty() {
                continue;
            }
            match solve_pose(&view.points, &models[camera], solver) {
                Ok(estimate) => views.push(SolvedView {
                    camera,
                    points: view.points.clone(),
                    camera_from_target: Some(estimate.camera_from_target.pose),
                }),
                Err(_) if view.points.len() >= MIN_ADJUSTED_POINTS => views.push(SolvedView {
                    camera,
                    points: view.points.clone(),
                    camera_from_target: None,
                }),
                Err(rejection) => solved.rejected.push(RejectedView {
                    frame: frame.name.clone(),
                    camera: view.camera.clone(),
                    reason: format!("no pose: {rejection}"),
                }),
            }
        }
        if views.len() >= 2 && views.iter().any(|view| view.camera_from_target.is_some()) {
            solved.frames.push(SolvedFrame {
                name: frame.name.clone(),
                views,
            });
        } else {
            solved.unshared_frames += 1;
        }
    }
    solved
}

/// Frames in which both cameras of a pair have a PnP pose.
fn shared_counts(frames: &[SolvedFrame], cameras: usize) -> Vec<Vec<usize>> {
    let mut counts = vec![vec![0; cameras]; cameras];
    for frame in frames {
        let posed = || {
            frame
                .views
                .iter()
                .filter(|view| view.camera_from_target.is_some())
        };
        for first in posed() {
            for second in posed() {
                if first.camera != second.camera {
                    counts[first.camera][second.camera] += 1;
                }
            }
        }
    }
    counts
}

/// The cameras reachable from `reference` over pairs sharing `min` frames.
fn reachable(counts: &[Vec<usize>], reference: usize, min: usize) -> Vec<bool> {
    let mut reached = vec![false; counts.len()];
    reached[reference] = true;
    let mut stack = vec![reference];
    while let Some(camera) = stack.pop() {
        for (other, &count) in counts[camera].iter().enumerate() {
            if count >= min && !reached[other] {
                reached[other] = true;
                stack.push(other);
            }
        }
    }
    reached
}

/// Fails when a camera cannot be placed relative to the reference: it never
/// shares a frame with the reference's cameras, or too few.
pub(crate) fn check_connected(
    frames: &[SolvedFrame],
    names: &[&str],
    reference: usize,
    min_shared_frames: usize,
) -> Result<(), CalibError> {
    let counts = shared_counts(frames, names.len());
    let connected = reachable(&counts, reference, 1);
    if let Some(camera) = connected.iter().position(|reached| !reached) {
        return Err(CalibError::CameraNotConnected {
            camera: names[camera].to_string(),
            reference: names[reference].to_string(),
        });
    }
    let placed = reachable(&counts, reference, min_shared_frames);
    if let Some(camera) = placed.iter().position(|reached| !reached) {
        let found = counts[camera]
            .iter()
            .zip(&placed)
            .filter(|(_, reached)| **reached)
            .map(|(count, _)| *count)
            .max()
            .unwrap_or(0);
        return Err(CalibError::TooFewSharedFrames {
            camera: names[camera].to_string(),
            found,
            needed: min_shared_frames,
        });
    }
    Ok(())
}

/// Every camera's initial `reference_from_camera`: along the spanning tree
/// of the most shared frames, each edge the robust average of its per-frame
/// relative poses.
pub(crate) fn initial_cameras(
    frames: &[SolvedFrame],
    names: &[&str],
    reference: usize,
    min_shared_frames: usize,
) -> Result<Vec<Pose>, CalibError> {
    check_connected(frames, names, reference, min_shared_frames)?;
    let counts = shared_counts(frames, names.len());
    let mut reference_from_camera: Vec<Option<Pose>> = vec![None; names.len()];
    reference_from_camera[reference] = Some(Pose::identity());
    // Prim's maximum spanning tree: always attach the unplaced camera that
    // shares the most frames with a placed one.
    loop {
        let best = (0..names.len())
            .filter(|&placed| reference_from_camera[placed].is_some())
            .flat_map(|placed| {
                (0..names.len())
                    .filter(|&new| reference_from_camera[new].is_none())
                    .map(move |new| (placed, new))
            })
            .filter(|&(placed, new)| counts[placed][new] >= min_shared_frames)
            .max_by_key(|&(placed, new)| counts[placed][new]);
        let Some((placed, new)) = best else {
            break;
        };
        let samples: Vec<Pose> = frames
            .iter()
            .filter_map(|frame| {
                let pose_of = |camera: usize| {
                    frame
                        .views
                        .iter()
                        .find(|view| view.camera == camera)
                        .and_then(|view| view.camera_from_target)
                };
                Some(pose_of(placed)? * pose_of(new)?.inverse())
            })
            .collect();
        let Some(placed_from_new) = robust_average(&samples) else {
            break;
        };
        reference_from_camera[new] =
            reference_from_camera[placed].map(|pose| pose * placed_from_new);
    }
    reference_from_camera
        .into_iter()
        .enumerate()
        .map(|(camera, pose)| {
            pose.ok_or_else(|| CalibError::CameraNotConnected {
                camera: names[camera].to_string(),
                reference: names[reference].to_string(),
            })
        })
        .collect()
}

/// Each frame's initial `reference_from_target`, from its posed view with
/// the most points.
pub(crate) fn initial_targets(frames: &[SolvedFrame], reference_from_camera: &[Pose]) -> Vec<Pose> {
    frames
        .iter()
        .map(|frame| {
            frame
                .views
                .iter()
                .filter_map(|view| Some((view.points.len(), view.camera, view.camera_from_target?)))
                .max_by_key(|(points, _, _)| *points)
                .map_or(Pose::identity(), |(_, camera, camera_from_target)| {
                    reference_from_camera[camera] * camera_from_target
                })
        })
        .collect()
}

/// The mean of the poses near their medoid; `None` for no pose.
pub(crate) fn robust_average(samples: &[Pose]) -> Option<Pose> {
    let distance = |a: &Pose, b: &Pose| {
        a.rotation.angle_to(&b.rotation) / MEDOID_ROTATION_SCALE_RAD
            + (a.translation.vector - b.translation.vector).norm() / MEDOID_TRANSLATION_SCALE_M
    };
    let medoid = samples.iter().min_by(|a, b| {
        let cost = |pose: &Pose| {
            samples
                .iter()
                .map(|other| distance(pose, other))
                .sum::<f64>()
        };
        cost(a).total_cmp(&cost(b))
    })?;
    let angles: Vec<f64> = samples
        .iter()
        .map(|pose| pose.rotation.angle_to(&medoid.rotation))
        .collect();
    let offsets: Vec<f64> = samples
        .iter()
        .map(|pose| (pose.translation.vector - medoid.translation.vector).norm())
        .collect();
    let angle_gate = (AVERAGE_GATE_MEDIANS * median(&angles)).max(AVERAGE_GATE_FLOOR_RAD);
    let offset_gate = (AVERAGE_GATE_MEDIANS * median(&offsets)).max(AVERAGE_GATE_FLOOR_M);
    let mut translation = Vector3::zeros();
    let mut quaternion = Quaternion::new(0.0, 0.0, 0.0, 0.0);
    let mut count = 0.0;
    let reference = medoid.rotation.into_inner();
    for ((pose, angle), offset) in samples.iter().zip(&angles).zip(&offsets) {
        if *angle > angle_gate || *offset > offset_gate {
            continue;
        }
        translation += pose.translation.vector;
        let q = pose.rotation.into_inner();
        quaternion += if q.dot(&reference) < 0.0 { -q } else { q };
        count += 1.0;
    }
    if count == 0.0 {
        return Some(*medoid);
    }
    Some(Pose::from_parts(
        Translation3::from(translation / count),
        UnitQuaternion::from_quaternion(quaternion),
    ))
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(0.0)
}
