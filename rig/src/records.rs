//! The JSON Lines pose records of the contract (section 2).

use geometry::{Covariance6, PoseWithCovariance};
use nalgebra::{Translation3, Vector3};
use serde::{Deserialize, Serialize};

/// One frame of the `track` output (and of `truth.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Frame index from 0.
    pub frame: u64,
    /// Seconds from the first frame.
    pub stamp: f64,
    /// Every pose seen in this frame; an unseen target is absent.
    pub poses: Vec<PoseRecord>,
    /// The rubber band, when the rig has a `[band]` (contract section 3).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band: Option<BandRecord>,
}

/// The band in one frame (contract section 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandRecord {
    pub board: String,
    pub camera: String,
    /// `tracked` or `lost` (then no points).
    pub status: String,
    /// Closed centreline, counter-clockwise seen from the camera, metres in
    /// the board frame's x–y plane.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub points: Vec<[f64; 2]>,
    /// Per point `[xx, xy, yy]`, m².
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub covariance: Vec<[f64; 3]>,
    #[serde(default)]
    pub pegs_inside: Vec<String>,
    #[serde(default)]
    pub pegs_touched: Vec<String>,
    /// Only when the rig names a target shape.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_reached: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape_error: Option<ShapeErrorRecord>,
}

/// The band's error against the taut target loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShapeErrorRecord {
    pub mean_mm: f64,
    pub hausdorff_mm: f64,
    pub iou: f64,
}

/// One `parent_from_child` pose with covariance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    pub parent: String,
    pub child: String,
    /// Metres.
    pub translation: [f64; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
    /// 6×6 row-major, (x, y, z, rot_x, rot_y, rot_z), m² and rad².
    pub covariance: Vec<f64>,
    /// Cameras whose images contributed.
    #[serde(default)]
    pub cameras: Vec<String>,
    /// RMS reprojection residual of the corners used, pixels.
    #[serde(default)]
    pub residual_px: f64,
    /// The static cameras (`static = true`) whose pose fused over time
    /// placed this pose, instead of this frame's view of the reference
    /// alone; absent when none did.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fused_cameras: Vec<String>,
}

impl PoseRecord {
    /// The record of an estimate.
    pub fn new(
        parent: &str,
        child: &str,
        estimate: &PoseWithCovariance,
        cameras: Vec<String>,
        residual_px: f64,
    ) -> PoseRecord {
        let t = estimate.pose.translation.vector;
        let covariance = estimate.covariance;
        PoseRecord {
            parent: parent.to_string(),
            child: child.to_string(),
            translation: [t.x, t.y, t.z],
            rotation: geometry::quaternion_xyzw(&estimate.pose.rotation),
            covariance: (0..36).map(|i| covariance[(i / 6, i % 6)]).collect(),
            cameras,
            residual_px,
            fused_cameras: Vec::new(),
        }
    }

    /// The record, noting the static cameras whose fused pose placed it.
    pub fn with_fused_cameras(mut self, fused_cameras: Vec<String>) -> PoseRecord {
        self.fused_cameras = fused_cameras;
        self
    }

    /// The estimate this record holds, or `None` when the record is malformed
    /// (a zero quaternion or a covariance that is not 36 numbers).
    pub fn estimate(&self) -> Option<PoseWithCovariance> {
        let rotation = geometry::unit_quaternion_from_xyzw(self.rotation)?;
        if self.covariance.len() != 36 {
            return None;
        }
        let covariance = Covariance6::from_row_slice(&self.covariance);
        let [x, y, z] = self.translation;
        Some(PoseWithCovariance::new(
            geometry::Pose::from_parts(Translation3::from(Vector3::new(x, y, z)), rotation),
            covariance,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geometry::Pose;
    use nalgebra::UnitQuaternion;

    #[test]
    fn pose_record_round_trips_through_json() {
        let mut covariance = Covariance6::identity() * 1e-6;
        covariance[(0, 5)] = 2e-7;
        covariance[(5, 0)] = 2e-7;
        let estimate = PoseWithCovariance::new(
            Pose::from_parts(
                Translation3::new(0.7, 0.01, 0.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, 0.785),
            ),
            covariance,
        );
        let record = PoseRecord::new(
            "table",
            "robot_right",
            &estimate,
            vec!["front".into()],
            0.21,
        );
        let line = serde_json::to_string(&FrameRecord {
            frame: 0,
            stamp: 0.0,
            poses: vec![record],
            band: None,
        })
        .expect("serialises");
        let back: FrameRecord = serde_json::from_str(&line).expect("parses");
        let recovered = back.poses[0].estimate().expect("well formed");
        assert!(
            (recovered.pose.translation.vector - estimate.pose.translation.vector).norm() < 1e-15
        );
        assert_eq!(recovered.covariance[(0, 5)], 2e-7);
        assert!(line.contains("\"parent\":\"table\""));
    }
}
