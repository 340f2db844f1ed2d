//! One frame of the rig: detect in every camera, place every camera in the
//! reference frame, compose and fuse the target poses.

use charuco::{DetectorParams, ImageDetections, RigDetector, TargetOutcome};
use geometry::{fuse_information_weighted, PoseWithCovariance};
use opencv::core::Mat;
use rig::{FrameRecord, PoseRecord, Rig};

use crate::camera_relations::CameraRelations;

/// Failures that stop the tracker from being built.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error("camera {camera:?}: {source}")]
    Detector {
        camera: String,
        #[source]
        source: charuco::CharucoError,
    },
}

/// Something worth telling the user about one frame; the frame goes on.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameWarning {
    pub camera: Option<String>,
    pub target: Option<String>,
    pub message: String,
}

impl std::fmt::Display for FrameWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (&self.camera, &self.target) {
            (Some(camera), Some(target)) => write!(f, "{camera}/{target}: {}", self.message),
            (Some(camera), None) => write!(f, "{camera}: {}", self.message),
            (None, Some(target)) => write!(f, "{target}: {}", self.message),
            (None, None) => write!(f, "{}", self.message),
        }
    }
}

/// One camera's detections in a frame, kept for annotation.
#[derive(Debug, Clone)]
pub struct CameraView {
    pub camera: String,
    pub detections: ImageDetections,
    /// The camera in the reference frame, when it could be placed.
    pub reference_from_camera: Option<PoseWithCovariance>,
    /// The cameras whose view of the reference board placed it: itself, or
    /// the cameras it is related to when it cannot see the board.
    pub placed_by: Vec<String>,
}

/// The tracker's answer for one frame.
#[derive(Debug, Clone)]
pub struct TrackedFrame {
    pub record: FrameRecord,
    pub views: Vec<CameraView>,
    pub warnings: Vec<FrameWarning>,
}

/// A target pose from one camera, already in the reference frame.
struct Placed {
    camera: String,
    reference_from_target: PoseWithCovariance,
    residual_px: f64,
    points: usize,
}

/// The tracker of a whole rig, built once per run.
pub struct RigTracker {
    rig: Rig,
    detectors: Vec<(String, RigDetector)>,
    reference_index: usize,
    relations: CameraRelations,
    band: band_shape::BandTracker,
}

impl RigTracker {
    /// A tracker for every camera of the rig.
    pub fn new(rig: Rig, params: DetectorParams) -> Result<RigTracker, TrackerError> {
        let mut detectors = Vec::new();
        for camera in &rig.cameras {
            let detector =
                RigDetector::new(&rig, &camera.name, params.clone()).map_err(|source| {
                    TrackerError::Detector {
                        camera: camera.name.clone(),
                        source,
                    }
                })?;
            detectors.push((camera.name.clone(), detector));
        }
        let reference_index = rig
            .targets
            .iter()
            .position(|target| target.name == rig.reference)
            .unwrap_or_default();
        Ok(RigTracker {
            rig,
            detectors,
            reference_index,
            relations: CameraRelations::default(),
            band: band_shape::BandTracker::default(),
        })
    }

    /// The rig being tracked.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The detector of a camera.
    pub fn detector(&self, camera: &str) -> Option<&RigDetector> {
        self.detectors
            .iter()
            .find(|(name, _)| name == camera)
            .map(|(_, detector)| detector)
    }

    /// Checks that an image of `camera` has the size its intrinsics were
    /// calibrated for: a mismatch is a wrong intrinsics file, not a bad frame.
    pub fn check_image_size(
        &self,
        camera: &str,
        width: u32,
        height: u32,
    ) -> Result<(), TrackerError> {
        let Some(spec) = self.rig.camera(camera) else {
            return Ok(());
        };
        let intrinsics = &spec.intrinsics;
        if (intrinsics.image_width, intrinsics.image_height) == (width, height) {
            return Ok(());
        }
        Err(TrackerError::Detector {
            camera: camera.to_string(),
            source: charuco::CharucoError::ImageSizeMismatch {
                camera: camera.to_string(),
                width,
                height,
                expected_width: intrinsics.image_width,
                expected_height: intrinsics.image_height,
                intrinsics: spec.intrinsics_path.display().to_string(),
            },
        })
    }

    /// Starts from known camera relations (e.g. `calibrate extrinsics`), so
    /// that a camera that never sees the reference target is placed from the
    /// first frame on; relations observed in the run are fused into them.
    pub fn with_camera_relations(mut self, relations: CameraRelations) -> RigTracker {
        self.relations = relations;
        self
    }

    /// The camera relations learned so far.
    pub fn relations(&self) -> &CameraRelations {
        &self.relations
    }

    /// Tracks one frame: `images` holds the cameras that delivered an image.
    pub fn track(
        &mut self,
        frame: u64,
        stamp_secs: f64,
        images: &[(String, &Mat)],
    ) -> TrackedFrame {
        self.track_with_gripper_tips(frame, stamp_secs, images, &[])
    }

    /// [`RigTracker::track`], with the robots' gripper tips at this stamp
    /// (from their kinematics): the band is not measured where they are.
    pub fn track_with_gripper_tips(
        &mut self,
        frame: u64,
        stamp_secs: f64,
        images: &[(String, &Mat)],
        gripper_tips: &[rig::GripperTip],
    ) -> TrackedFrame {
        let mut warnings = Vec::new();
        let mut views = Vec::new();
        for (camera, image) in images {
            let Some(detector) = self.detector(camera) else {
                warnings.push(FrameWarning {
                    camera: Some(camera.clone()),
                    target: None,
                    message: "not a camera of the rig; image ignored".into(),
                });
                continue;
            };
            match detector.detect(image) {
                Ok(detections) => {
                    let reference_from_camera =
                        match &detections.targets[self.reference_index].outcome {
                            TargetOutcome::Pose(estimate) => {
                                Some(estimate.camera_from_target.inverse())
                            }
                            _ => None,
                        };
                    let placed_by = if reference_from_camera.is_some() {
                        vec![camera.clone()]
                    } else {
                        Vec::new()
                    };
                    views.push(CameraView {
                        camera: camera.clone(),
                        detections,
                        reference_from_camera,
                        placed_by,
                    });
                }
                Err(error) => warnings.push(FrameWarning {
                    camera: Some(camera.clone()),
                    target: None,
                    message: error.to_string(),
                }),
            }
        }
        self.learn_relations(&views);
        self.place_unplaced_cameras(&mut views, &mut warnings);
        let mut record = self.compose_record(frame, stamp_secs, &views, &mut warnings);
        if let Some(band) = &self.rig.band {
            let band_camera = &self.rig.cameras[band.camera].name;
            let camera_model = self
                .detectors
                .iter()
                .find(|(name, _)| name == band_camera)
                .map(|(_, detector)| detector.camera());
            record.band = Some(crate::band::band_record(
                &mut self.band,
                &self.rig,
                band,
                &views,
                images,
                camera_model,
                gripper_tips,
                &record.poses,
                &mut warnings,
            ));
        }
        TrackedFrame {
            record,
            views,
            warnings,
        }
    }

    fn learn_relations(&mut self, views: &[CameraView]) {
        for (index, first) in views.iter().enumerate() {
            for second in &views[index + 1..] {
                if let (Some(a), Some(b)) =
                    (&first.reference_from_camera, &second.reference_from_camera)
                {
                    self.relations.observe(&first.camera, a, &second.camera, b);
                }
            }
        }
    }

    /// A camera that does not see the reference board this frame is placed
    /// through a camera that does and the learned relation between them.
    fn place_unplaced_cameras(&self, views: &mut [CameraView], warnings: &mut Vec<FrameWarning>) {
        let placed: Vec<(String, PoseWithCovariance)> = views
            .iter()
            .filter_map(|view| {
                view.reference_from_camera
                    .map(|pose| (view.camera.clone(), pose))
            })
            .collect();
        for view in views
            .iter_mut()
            .filter(|view| view.reference_from_camera.is_none())
        {
            let (anchors, candidates): (Vec<String>, Vec<PoseWithCovariance>) = placed
                .iter()
                .filter_map(|(anchor, reference_from_anchor)| {
                    self.relations
                        .a_from_b(anchor, &view.camera)
                        .map(|anchor_from_camera| {
                            (
                                anchor.clone(),
                                reference_from_anchor.compose(&anchor_from_camera),
                            )
                        })
                })
                .unzip();
            if candidates.is_empty() {
                let has_targets = view
                    .detections
                    .targets
                    .iter()
                    .any(|target| matches!(target.outcome, TargetOutcome::Pose(_)));
                if has_targets {
                    warnings.push(FrameWarning {
                        camera: Some(view.camera.clone()),
                        target: None,
                        message: format!(
                            "cannot be placed: it does not see {:?} and no relation to a camera that does is known yet",
                            self.rig.reference
                        ),
                    });
                }
                continue;
            }
            view.reference_from_camera = fuse_information_weighted(&candidates).ok();
            view.placed_by = anchors;
        }
    }

    fn compose_record(
        &self,
        frame: u64,
        stamp_secs: f64,
        views: &[CameraView],
        warnings: &mut Vec<FrameWarning>,
    ) -> FrameRecord {
        let reference = &self.rig.reference;
        let mut poses = Vec::new();
        for view in views {
            if let Some(reference_from_camera) = &view.reference_from_camera {
                let residual = match &view.detections.targets[self.reference_index].outcome {
                    TargetOutcome::Pose(estimate) => estimate.residual_px,
                    _ => 0.0,
                };
                poses.push(PoseRecord::new(
                    reference,
                    &view.camera,
                    reference_from_camera,
                    view.placed_by.clone(),
                    residual,
                ));
            }
        }
        for (target_index, target) in self.rig.targets.iter().enumerate() {
            if target_index == self.reference_index {
                continue;
            }
            let mut placed = Vec::new();
            for view in views {
                let result = &view.detections.targets[target_index];
                match (&result.outcome, &view.reference_from_camera) {
                    (TargetOutcome::Pose(estimate), Some(reference_from_camera)) => {
                        placed.push(Placed {
                            camera: view.camera.clone(),
                            reference_from_target: reference_from_camera
                                .compose(&estimate.camera_from_target),
                            residual_px: estimate.residual_px,
                            points: estimate.inliers,
                        })
                    }
                    (TargetOutcome::Rejected(reason), _) => warnings.push(FrameWarning {
                        camera: Some(view.camera.clone()),
                        target: Some(target.name.clone()),
                        message: format!("no pose: {reason}"),
                    }),
                    _ => {}
                }
            }
            if let Some(record) = fuse_placed(reference, &target.name, &placed, warnings) {
                poses.push(record);
            }
        }
        FrameRecord {
            frame,
            stamp: stamp_secs,
            poses,
            band: None,
        }
    }
}

/// Mahalanobis distance² beyond which two cameras' estimates of one target
/// contradict each other (χ²₆ at 99.9 %).
const CONSISTENCY_GATE: f64 = 22.46;

fn fuse_placed(
    reference: &str,
    target: &str,
    placed: &[Placed],
    warnings: &mut Vec<FrameWarning>,
) -> Option<PoseRecord> {
    let first = placed.first()?;
    let estimates: Vec<PoseWithCovariance> =
        placed.iter().map(|p| p.reference_from_target).collect();
    if placed.len() > 1 {
        for other in &placed[1..] {
            let combined = PoseWithCovariance::new(
                other.reference_from_target.pose,
                other.reference_from_target.covariance + first.reference_from_target.covariance,
            );
            if let Ok(distance) = geometry::nees(&first.reference_from_target.pose, &combined) {
                if distance > CONSISTENCY_GATE {
                    warnings.push(FrameWarning {
                        camera: None,
                        target: Some(target.to_string()),
                        message: format!(
                            "cameras {} and {} disagree (Mahalanobis² {distance:.1}); fused anyway",
                            first.camera, other.camera
                        ),
                    });
                }
            }
        }
    }
    let fused = fuse_information_weighted(&estimates).ok()?;
    let points: usize = placed.iter().map(|p| p.points).sum();
    let residual = (placed
        .iter()
        .map(|p| p.residual_px * p.residual_px * p.points as f64)
        .sum::<f64>()
        / points.max(1) as f64)
        .sqrt();
    let cameras = placed.iter().map(|p| p.camera.clone()).collect();
    Some(PoseRecord::new(
        reference, target, &fused, cameras, residual,
    ))
}
