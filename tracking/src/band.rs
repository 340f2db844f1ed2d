//! The rubber band in a frame: found in the band camera's image, on the board
//! that camera sees, and described as the contract's `band` member.

use band_shape::{
    add_board_pose_uncertainty, pegs_inside, pegs_touched, shape_error, taut_loop, BandOutcome,
    BandTracker, ClosedLoop, HiddenDisc,
};
use charuco::TargetOutcome;
use geometry::{unit_quaternion_from_xyzw, Covariance6, Pose, PoseWithCovariance};
use nalgebra::{Point2, Point3, Translation3};
use opencv::core::Mat;
use rig::{BandRecord, BandSpec, GripperTip, PoseRecord, Rig, ShapeErrorRecord};

use crate::tracker::{CameraView, FrameWarning};

/// A peg counts as touched when the band's centreline passes within its
/// radius plus half the band's width plus this much, metres.
pub const TOUCH_TOLERANCE_M: f64 = 1e-3;
/// The target shape counts as reached when the band touches exactly the
/// target's pegs in the target's cyclic order and stays this close to the
/// taut target loop everywhere (Hausdorff), millimetres.
pub const TARGET_HAUSDORFF_MM: f64 = 3.0;

/// The band member of one frame; `tracker` carries the band's shape from
/// frame to frame.
#[allow(clippy::too_many_arguments)]
pub(crate) fn band_record(
    tracker: &mut BandTracker,
    rig: &Rig,
    band: &BandSpec,
    views: &[CameraView],
    images: &[(String, &Mat)],
    camera_model: Option<&geometry::CameraModel>,
    tips: &[GripperTip],
    poses: &[PoseRecord],
    warnings: &mut Vec<FrameWarning>,
) -> BandRecord {
    let camera = rig.cameras[band.camera].name.clone();
    let board = rig.targets[band.board].name.clone();
    let lost = |reason: String, warnings: &mut Vec<FrameWarning>| {
        warnings.push(FrameWarning {
            camera: Some(camera.clone()),
            target: Some("band".into()),
            message: format!("band lost: {reason}"),
        });
        BandRecord {
            board: board.clone(),
            camera: camera.clone(),
            status: "lost".into(),
            points: Vec::new(),
            covariance: Vec::new(),
            pegs_inside: Vec::new(),
            pegs_touched: Vec::new(),
            target_reached: None,
            shape_error: None,
        }
    };
    let (Some((_, image)), Some(view), Some(camera_model)) = (
        images.iter().find(|(name, _)| *name == camera),
        views.iter().find(|view| view.camera == camera),
        camera_model,
    ) else {
        return lost("no image from the band camera".into(), warnings);
    };
    // The board as this frame's view places it; else through the camera's
    // place in the reference frame (a static camera's fused pose, or a
    // camera related to one that sees the reference) and the board's.
    let camera_from_board = match &view.detections.targets[band.board].outcome {
        TargetOutcome::Pose(board_estimate) => board_estimate.camera_from_target,
        _ => match placed_board(rig, &board, view, poses) {
            Some(camera_from_board) => camera_from_board,
            None => return lost(format!("the band camera does not see {board:?}"), warnings),
        },
    };
    let board_from_camera = camera_from_board.pose.inverse();
    let placement = TipPlacement {
        rig,
        board_from_camera: &board_from_camera,
        reference_from_camera: view.reference_from_camera.as_ref().map(|p| &p.pose),
        poses,
    };
    let hidden: Vec<HiddenDisc> = tips
        .iter()
        .filter_map(|tip| match placement.hidden_disc(tip, band) {
            Ok(disc) => Some(disc),
            Err(reason) => {
                warnings.push(FrameWarning {
                    camera: Some(camera.clone()),
                    target: Some("band".into()),
                    message: format!("gripper tip in {:?} not masked: {reason}", tip.frame),
                });
                None
            }
        })
        .collect();
    let mut estimate = match tracker.update(image, camera_model, &board_from_camera, band, &hidden)
    {
        Ok(BandOutcome::Tracked(estimate)) => estimate,
        Ok(BandOutcome::Lost { reason }) => return lost(reason, warnings),
        Err(error) => return lost(error.to_string(), warnings),
    };
    // The board's own pose uncertainty moves the plane the band is mapped
    // onto (a board placed by one marker: a millimetre far from it).
    add_board_pose_uncertainty(
        &mut estimate,
        camera_model,
        &camera_from_board,
        band.height_m,
    );
    let centreline = &estimate.centreline;
    let touched = pegs_touched(centreline, &band.pegs, band.width_m, TOUCH_TOLERANCE_M);
    let (target_reached, shape) = match &band.target {
        Some(target) => target_comparison(band, target, centreline, &touched),
        None => (None, None),
    };
    BandRecord {
        board,
        camera,
        status: "tracked".into(),
        points: centreline
            .points_in_board
            .iter()
            .map(|p| [p.x, p.y])
            .collect(),
        covariance: estimate
            .covariances
            .iter()
            .map(|c| [c[(0, 0)], c[(0, 1)], c[(1, 1)]])
            .collect(),
        pegs_inside: pegs_inside(centreline, &band.pegs),
        pegs_touched: touched,
        target_reached,
        shape_error: shape,
    }
}

/// What places a gripper tip on the band's plane this frame.
struct TipPlacement<'a> {
    rig: &'a Rig,
    board_from_camera: &'a Pose,
    reference_from_camera: Option<&'a Pose>,
    poses: &'a [PoseRecord],
}

impl TipPlacement<'_> {
    /// The disc of the band's plane the tip's sphere hides from the band
    /// camera: its shadow along the camera's rays (or the sphere's own
    /// size where the tip is below the plane, pressing the band).
    fn hidden_disc(&self, tip: &GripperTip, band: &BandSpec) -> Result<HiddenDisc, String> {
        let board_name = &self.rig.targets[band.board].name;
        let tip_in_frame = Point3::from(tip.position);
        let tip_in_board = if &tip.frame == board_name {
            tip_in_frame
        } else {
            let Some(reference_from_camera) = self.reference_from_camera else {
                return Err("the band camera is not placed in the reference frame".into());
            };
            let board_from_reference = self.board_from_camera * reference_from_camera.inverse();
            let reference_from_frame = if tip.frame == self.rig.reference {
                Pose::identity()
            } else {
                let Some(record) = self.poses.iter().find(|p| p.child == tip.frame) else {
                    return Err(format!("no pose of {:?} in this frame", tip.frame));
                };
                pose_of(record)?
            };
            board_from_reference * reference_from_frame * tip_in_frame
        };
        let camera_in_board = Point3::from(self.board_from_camera.translation.vector);
        let ray = tip_in_board - camera_in_board;
        if ray.z.abs() < 1e-9 {
            return Err("the tip is level with the camera".into());
        }
        let scale = (band.height_m - camera_in_board.z) / ray.z;
        if scale <= 0.0 {
            return Err("the tip is behind the band camera".into());
        }
        let on_plane = camera_in_board + ray * scale;
        Ok(HiddenDisc {
            centre_in_board: Point2::new(on_plane.x, on_plane.y),
            radius_m: tip.radius * scale.max(1.0),
            holds_band: (tip_in_board.z - band.height_m).abs() <= tip.radius,
        })
    }
}

/// `camera_from_board` for a band camera whose view does not place the
/// board this frame: the camera's place in the reference frame composed
/// with the board's (the board itself the reference, or placed this frame).
fn placed_board(
    rig: &Rig,
    board: &str,
    view: &CameraView,
    poses: &[PoseRecord],
) -> Option<PoseWithCovariance> {
    let reference_from_camera = view.reference_from_camera.as_ref()?;
    let reference_from_board = if rig.reference == board {
        PoseWithCovariance::exact(Pose::identity())
    } else {
        let record = poses
            .iter()
            .find(|record| record.parent == rig.reference && record.child == board)?;
        let covariance = Covariance6::from_row_slice(record.covariance.get(..36)?);
        PoseWithCovariance::new(pose_of(record).ok()?, covariance)
    };
    Some(
        reference_from_camera
            .inverse()
            .compose(&reference_from_board),
    )
}

fn pose_of(record: &PoseRecord) -> Result<Pose, String> {
    let rotation = unit_quaternion_from_xyzw(record.rotation)
        .ok_or_else(|| format!("the pose of {:?} has no valid rotation", record.child))?;
    let [x, y, z] = record.translation;
    Ok(Pose::from_parts(Translation3::new(x, y, z), rotation))
}

fn target_comparison(
    band: &BandSpec,
    target: &[usize],
    centreline: &ClosedLoop,
    touched: &[String],
) -> (Option<bool>, Option<ShapeErrorRecord>) {
    let circles: Vec<_> = target
        .iter()
        .map(|&index| (band.pegs[index].centre_in_board, band.pegs[index].radius_m))
        .collect();
    let Ok(target_loop) = taut_loop(&circles, band.width_m) else {
        return (Some(false), None);
    };
    let Some(error) = shape_error(centreline, &target_loop) else {
        return (Some(false), None);
    };
    let target_names: Vec<String> = target
        .iter()
        .map(|&index| band.pegs[index].name.clone())
        .collect();
    let reached = same_cycle(touched, &target_names) && error.hausdorff_mm <= TARGET_HAUSDORFF_MM;
    (
        Some(reached),
        Some(ShapeErrorRecord {
            mean_mm: error.mean_mm,
            hausdorff_mm: error.hausdorff_mm,
            iou: error.iou,
        }),
    )
}

/// True when `a` is `b` up to where the cycle starts and its direction.
fn same_cycle(a: &[String], b: &[String]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    if a.is_empty() {
        return true;
    }
    let n = a.len();
    (0..n).any(|shift| {
        (0..n).all(|k| a[(k + shift) % n] == b[k]) || (0..n).all(|k| a[(shift + n - k) % n] == b[k])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cycles_match_whatever_their_start_and_direction() {
        let names = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        let target = names(&["A", "B", "C", "D"]);
        assert!(same_cycle(&names(&["C", "D", "A", "B"]), &target));
        assert!(same_cycle(&names(&["D", "C", "B", "A"]), &target));
        assert!(!same_cycle(&names(&["A", "C", "B", "D"]), &target));
        assert!(!same_cycle(&names(&["A", "B", "C"]), &target));
    }
}
