//! One frame of the rig: detect in every camera, place every camera in the
//! reference frame, compose and fuse the target poses.

use charuco::{DetectorParams, ImageDetections, RigDetector, TargetOutcome};
use geometry::{fuse_information_weighted, PoseWithCovariance};
use opencv::core::Mat;
use rig::{FrameRecord, PoseRecord, Rig};

use std::collections::HashMap;

use crate::camera_relations::CameraRelations;
use crate::static_camera::{StaticCamera, StaticUpdate, BUMP_GATE};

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
    /// Placed by its own pose fused over time (a static camera), not by
    /// this frame's view alone.
    pub fused: bool,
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
    /// The fused pose of every camera the rig declares static.
    static_cameras: HashMap<String, StaticCamera>,
    /// Per static camera, the targets as it last placed them.
    last_static_targets: HashMap<String, Vec<(usize, PoseWithCovariance)>>,
    /// Per marker target, the RMS residuals of its first poses, until it is
    /// judged (then `None`): markers stuck off the rig's geometry fit badly.
    marker_fit: HashMap<usize, Option<Vec<f64>>>,
}

/// Poses of a marker target judged before saying its markers are off.
const MARKER_FIT_FRAMES: usize = 3;
/// Median RMS residual beyond which a marker target's markers are not where
/// the rig says, px: edge-line corners fit to a few tenths, markers stuck
/// 8 mm off leave 2–5 px.
const MAX_MARKER_FIT_PX: f64 = 1.0;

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
            detectors,
            reference_index,
            relations: CameraRelations::default(),
            band: band_shape::BandTracker::default(),
            static_cameras: rig
                .cameras
                .iter()
                .filter(|camera| camera.static_camera)
                .map(|camera| (camera.name.clone(), StaticCamera::default()))
                .collect(),
            last_static_targets: HashMap::new(),
            marker_fit: HashMap::new(),
            rig,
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
                        fused: false,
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
        self.fuse_static_cameras(&mut views, &mut warnings);
        self.place_unplaced_cameras(&mut views, &mut warnings);
        self.judge_marker_fit(&views, &mut warnings);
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

    /// Static cameras: a frame's board pose is fused with the earlier ones
    /// (a contradiction is a bump: the fusion restarts from it); a frame
    /// without one is placed by the fused pose unless every target it sees
    /// moved at once (a bump while the board was unreadable).
    fn fuse_static_cameras(&mut self, views: &mut [CameraView], warnings: &mut Vec<FrameWarning>) {
        for view in views.iter_mut() {
            let Some(fusion) = self.static_cameras.get_mut(&view.camera) else {
                continue;
            };
            match view.reference_from_camera {
                Some(measured) => {
                    if let StaticUpdate::Bumped {
                        mahalanobis_squared,
                    } = fusion.update(measured)
                    {
                        warnings.push(FrameWarning {
                            camera: Some(view.camera.clone()),
                            target: None,
                            message: format!(
                                "static camera moved (its board pose is {mahalanobis_squared:.0} Mahalanobis² from the fused one): fusion restarted"
                            ),
                        });
                    }
                    if fusion.frames() > 1 {
                        view.reference_from_camera = fusion.fused().copied();
                        view.fused = true;
                    }
                }
                None => {
                    let Some(fused) = fusion.fused().copied() else {
                        continue;
                    };
                    let moved = targets_moved_together(
                        &fused,
                        &view.detections,
                        self.last_static_targets.get(&view.camera),
                        self.reference_index,
                    );
                    if moved {
                        fusion.restart();
                        self.last_static_targets.remove(&view.camera);
                        warnings.push(FrameWarning {
                            camera: Some(view.camera.clone()),
                            target: None,
                            message: format!(
                                "static camera moved (every target it sees moved at once) while {:?} is not readable: not placed until it is",
                                self.rig.reference
                            ),
                        });
                        continue;
                    }
                    view.reference_from_camera = Some(fused);
                    view.placed_by = vec![view.camera.clone()];
                    view.fused = true;
                }
            }
            // The targets as this camera places them, for the next frame's
            // check.
            if let Some(reference_from_camera) = view.reference_from_camera {
                let placed = placed_targets(
                    &reference_from_camera,
                    &view.detections,
                    self.reference_index,
                );
                if !placed.is_empty() {
                    self.last_static_targets.insert(view.camera.clone(), placed);
                }
            }
        }
    }

    /// Says once per marker target when its first poses fit its markers
    /// far worse than markers fit (they were stuck down off the rig's
    /// geometry), naming the command that measures where they are.
    fn judge_marker_fit(&mut self, views: &[CameraView], warnings: &mut Vec<FrameWarning>) {
        for view in views {
            for result in &view.detections.targets {
                let spec = &self.rig.targets[result.target];
                if spec.charuco().is_some() {
                    continue;
                }
                let TargetOutcome::Pose(estimate) = &result.outcome else {
                    continue;
                };
                let entry = self
                    .marker_fit
                    .entry(result.target)
                    .or_insert_with(|| Some(Vec::new()));
                let Some(residuals) = entry else {
                    continue;
                };
                residuals.push(estimate.residual_px);
                if residuals.len() < MARKER_FIT_FRAMES {
                    continue;
                }
                residuals.sort_by(f64::total_cmp);
                let median = residuals[residuals.len() / 2];
                *entry = None;
                if median > MAX_MARKER_FIT_PX {
                    warnings.push(FrameWarning {
                        camera: Some(view.camera.clone()),
                        target: Some(spec.name.clone()),
                        message: format!(
                            "its markers fit the rig's geometry only to {median:.1} px RMS (well-placed markers fit to a few tenths): they are not where {} says; measure where they are with `benchvision survey --rig {} --input RECORDING --target {} --out surveyed_rig.toml`",
                            self.rig.path.display(),
                            self.rig.path.display(),
                            spec.name
                        ),
                    });
                }
            }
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
                    let why = match &view.detections.targets[self.reference_index].outcome {
                        TargetOutcome::Rejected(reason) => {
                            format!("{:?} gave no pose ({reason})", self.rig.reference)
                        }
                        _ => format!("it does not see {:?}", self.rig.reference),
                    };
                    warnings.push(FrameWarning {
                        camera: Some(view.camera.clone()),
                        target: None,
                        message: format!(
                            "cannot be placed: {why} and no relation to a camera that does is known yet"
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
                poses.push(
                    PoseRecord::new(
                        reference,
                        &view.camera,
                        reference_from_camera,
                        view.placed_by.clone(),
                        residual,
                    )
                    .with_fused_cameras(if view.fused {
                        vec![view.camera.clone()]
                    } else {
                        Vec::new()
                    }),
                );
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
                let fused: Vec<String> = views
                    .iter()
                    .filter(|view| view.fused && record.cameras.contains(&view.camera))
                    .map(|view| view.camera.clone())
                    .collect();
                poses.push(record.with_fused_cameras(fused));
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

/// Every target the camera posed this frame, in the reference frame.
fn placed_targets(
    reference_from_camera: &PoseWithCovariance,
    detections: &ImageDetections,
    reference_index: usize,
) -> Vec<(usize, PoseWithCovariance)> {
    detections
        .targets
        .iter()
        .filter(|result| result.target != reference_index)
        .filter_map(|result| match &result.outcome {
            TargetOutcome::Pose(estimate) => Some((
                result.target,
                reference_from_camera.compose(&estimate.camera_from_target),
            )),
            _ => None,
        })
        .collect()
}

/// Whether, placed by the fused camera pose, every target seen (two at
/// least) is off where the camera last placed it: the camera moved, not
/// all of them.
fn targets_moved_together(
    fused: &PoseWithCovariance,
    detections: &ImageDetections,
    last: Option<&Vec<(usize, PoseWithCovariance)>>,
    reference_index: usize,
) -> bool {
    let Some(last) = last else {
        return false;
    };
    let now = placed_targets(fused, detections, reference_index);
    let compared: Vec<bool> = now
        .iter()
        .filter_map(|(target, pose)| {
            let (_, before) = last.iter().find(|(index, _)| index == target)?;
            let combined =
                PoseWithCovariance::new(before.pose, before.covariance + pose.covariance);
            geometry::nees(&pose.pose, &combined)
                .ok()
                .map(|distance| distance > BUMP_GATE)
        })
        .collect();
    compared.len() >= 2 && compared.iter().all(|&moved| moved)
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
