//! Ground truth of a rendered frame: the true poses in the contract's JSON
//! Lines format, and how many markers of each target the camera really sees.

use std::collections::BTreeMap;

use geometry::{Pose, PoseWithCovariance};
use nalgebra::{Point3, Vector3};
use rig::{FrameRecord, PoseRecord, TargetSpec};
use serde::{Deserialize, Serialize};

use crate::scene::SceneView;
use crate::CameraModel;

/// Corners closer than this to the image border (pixels) do not count as
/// inside the image.
pub const VISIBILITY_MARGIN_PX: f64 = 2.0;

/// One line of `truth.jsonl`: a contract frame record (so any reader of
/// pose files reads it as a [`FrameRecord`]) plus a `visibility` member.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthFrame {
    /// Frame index, stamp, and every true pose `table_from_<child>` (each
    /// present target, the reference itself as identity, and the camera),
    /// covariance zero, residual zero.
    #[serde(flatten)]
    pub record: FrameRecord,
    /// Per present target, the number of its markers that are fully visible:
    /// all four corners inside the image (with a
    /// [`VISIBILITY_MARGIN_PX`] margin) and the corners and centre not hidden
    /// by any other object.
    #[serde(default)]
    pub visibility: BTreeMap<String, u32>,
}

impl TruthFrame {
    /// The true `parent_from_child` pose of `child`, if present.
    pub fn pose(&self, child: &str) -> Option<Pose> {
        self.record
            .poses
            .iter()
            .find(|pose| pose.child == child)
            .and_then(PoseRecord::estimate)
            .map(|estimate| estimate.pose)
    }
}

/// The exact pose record of `parent_from_child` (zero covariance, zero
/// residual).
pub fn truth_record(parent: &str, child: &str, pose: &Pose, cameras: &[String]) -> PoseRecord {
    PoseRecord::new(
        parent,
        child,
        &PoseWithCovariance::exact(*pose),
        cameras.to_vec(),
        0.0,
    )
}

/// How many markers of `target` (placed at `table_from_target`) are fully
/// visible in the camera of `view`.
///
/// A marker counts when its four corners project inside the image with the
/// margin, and the rays to its four corners and its centre first meet an
/// object that carries `target` exactly at that point.
pub fn visible_markers(
    view: &SceneView<'_>,
    camera: &CameraModel,
    target: &TargetSpec,
    table_from_target: &Pose,
) -> u32 {
    let camera_from_table = view.table_from_camera.inverse();
    let mut count = 0;
    for marker in target.markers() {
        let corners = marker
            .corners_in_target
            .map(|corner| camera_from_table * (table_from_target * corner));
        let inside = corners.iter().all(|corner| {
            camera
                .project(corner)
                .is_some_and(|pixel| camera.contains(&pixel, VISIBILITY_MARGIN_PX))
        });
        if !inside {
            continue;
        }
        let centre = Point3::from(
            corners
                .iter()
                .fold(Vector3::zeros(), |sum, corner| sum + corner.coords)
                / 4.0,
        );
        let unhidden = corners.iter().chain(std::iter::once(&centre)).all(|point| {
            view.first_hit(&point.coords).is_some_and(|hit| {
                (hit.depth - 1.0).abs() < 1e-6
                    && view.scene.objects[hit.object].carries.as_deref()
                        == Some(target.name.as_str())
            })
        });
        if unhidden {
            count += 1;
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn truth_lines_read_as_plain_frame_records_and_back() {
        let pose = Pose::from_parts(
            Translation3::new(0.7, 0.1, 0.0),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.2),
        );
        let frame = TruthFrame {
            record: FrameRecord {
                frame: 3,
                stamp: 3.0,
                band: None,
                poses: vec![truth_record(
                    "table",
                    "robot_right",
                    &pose,
                    &["front".into()],
                )],
            },
            visibility: BTreeMap::from([("robot_right".to_string(), 4), ("table".into(), 27)]),
        };
        let line = serde_json::to_string(&frame).expect("serialises");
        assert!(line.contains("\"visibility\":{\"robot_right\":4,\"table\":27}"));
        let plain: FrameRecord = serde_json::from_str(&line).expect("a FrameRecord");
        assert_eq!(plain, frame.record);
        let back: TruthFrame = serde_json::from_str(&line).expect("a TruthFrame");
        assert_eq!(back, frame);
        let recovered = back.pose("robot_right").expect("present");
        assert!((recovered.translation.vector - pose.translation.vector).norm() < 1e-15);
        assert!(recovered.rotation.angle_to(&pose.rotation) < 1e-12);
        assert_eq!(back.record.poses[0].covariance, vec![0.0; 36]);
        // A plain poses line (no visibility) reads as a TruthFrame too.
        let plain_line = serde_json::to_string(&frame.record).expect("serialises");
        let without: TruthFrame = serde_json::from_str(&plain_line).expect("reads");
        assert!(without.visibility.is_empty());
    }
}
