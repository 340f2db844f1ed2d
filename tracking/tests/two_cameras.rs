//! Two rigidly mounted cameras: both placed from the table board, targets
//! fused, the relation learned while both see the board, and a target seen
//! only by a camera that cannot see the board still placed through it.
#![allow(clippy::unwrap_used)]

use charuco::DetectorParams;
use datasets::render::render;
use datasets::{RayMap, SahrOptions, SahrRenderer, ViewRanges};
use geometry::Pose;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use opencv::core::Mat;
use tracking::RigTracker;

mod common;
use common::{mat_of, without};

/// The rig of the renderer with a second camera `top` of the same intrinsics.
fn two_camera_rig(renderer: &SahrRenderer, dir: &std::path::Path) -> rig::Rig {
    let mut file = renderer.rig_file().unwrap();
    file.cameras.push(rig::CameraEntry {
        name: "top".into(),
        intrinsics: "front.yaml".into(),
        static_camera: false,
    });
    renderer
        .intrinsics()
        .write_opencv_yaml(&dir.join("front.yaml"))
        .unwrap();
    let path = dir.join("rig.toml");
    file.write(&path).unwrap();
    rig::Rig::load(&path).unwrap()
}

fn pose_of<'a>(record: &'a rig::FrameRecord, child: &str) -> Option<&'a rig::PoseRecord> {
    record.poses.iter().find(|pose| pose.child == child)
}

#[test]
fn second_camera_is_placed_and_fused_and_carries_targets_without_seeing_the_board() {
    let options = SahrOptions {
        seed: 515,
        occlude_one_marker: 0.0,
        view: ViewRanges {
            distance_m: (1.0, 1.3),
            ..ViewRanges::default()
        },
        ..SahrOptions::default()
    };
    let renderer = SahrRenderer::new(&options).unwrap();
    let rays = RayMap::new(renderer.camera()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rig = two_camera_rig(&renderer, dir.path());
    let mut tracker = RigTracker::new(rig, DetectorParams::default()).unwrap();
    // The second camera sits 20 cm to the side of the first, turned 6° back
    // towards the scene: a rigid mount.
    let front_from_top = Pose::from_parts(
        Translation3::new(0.2, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -6f64.to_radians()),
    );
    for frame in 0..6u64 {
        let setup = renderer.frame_setup(frame).unwrap();
        let table_from_top = setup.table_from_front * front_from_top;
        // Frames 4 and 5: the top camera cannot see the board; in frame 5
        // the front camera cannot see robot_right either.
        let top_scene = if frame >= 4 {
            without(&setup.scene, "table")
        } else {
            setup.scene.clone()
        };
        let front_scene = if frame == 5 {
            without(&setup.scene, "robot_right")
        } else {
            setup.scene.clone()
        };
        let front = mat_of(
            &render(
                &front_scene,
                &rays,
                &setup.table_from_front,
                &setup.settings,
            )
            .unwrap(),
        );
        let top = mat_of(&render(&top_scene, &rays, &table_from_top, &setup.settings).unwrap());
        let tracked = tracker.track(
            frame,
            frame as f64,
            &[("front".into(), &front), ("top".into(), &top)],
        );
        let record = &tracked.record;
        for warning in &tracked.warnings {
            eprintln!("frame {frame}: {warning}");
        }

        let placed_top =
            pose_of(record, "top").unwrap_or_else(|| panic!("frame {frame}: top not placed"));
        let top_estimate = placed_top.estimate().unwrap();
        let top_error_mm = 1e3 * geometry::translation_error_m(&table_from_top, &top_estimate.pose);
        eprintln!(
            "frame {frame}: top placed {top_error_mm:.3} mm from truth, cameras {:?}",
            placed_top.cameras
        );
        assert!(
            top_error_mm < 2.0,
            "frame {frame}: top {top_error_mm:.3} mm off"
        );
        let expected_placer = if frame >= 4 { "front" } else { "top" };
        assert_eq!(
            placed_top.cameras,
            vec![expected_placer.to_string()],
            "frame {frame}: who placed top"
        );

        let true_right = setup
            .targets
            .iter()
            .find(|(name, _)| name == "robot_right")
            .map(|(_, pose)| *pose);
        let Some(true_right) = true_right else {
            continue;
        };
        let right = pose_of(record, "robot_right")
            .unwrap_or_else(|| panic!("frame {frame}: robot_right missing"));
        let estimate = right.estimate().unwrap();
        let error_mm = 1e3 * geometry::translation_error_m(&true_right, &estimate.pose);
        let nees = geometry::nees(&true_right, &estimate).unwrap();
        eprintln!(
            "frame {frame}: robot_right {error_mm:.3} mm, NEES {nees:.1}, cameras {:?}",
            right.cameras
        );
        assert!(
            error_mm < 1.0,
            "frame {frame}: robot_right {error_mm:.3} mm off"
        );
        assert!(nees < 25.0, "frame {frame}: NEES {nees:.1}");
        match frame {
            0..=4 => assert_eq!(
                right.cameras,
                vec!["front".to_string(), "top".to_string()],
                "frame {frame}"
            ),
            _ => assert_eq!(
                right.cameras,
                vec!["top".to_string()],
                "frame {frame}: only top saw it"
            ),
        }
    }
}

/// The corners of the table board one camera sees, for the extrinsics.
fn board_points(
    detector: &charuco::RigDetector,
    rig: &rig::Rig,
    image: &Mat,
) -> Vec<charuco::PointObservation> {
    let detections = detector.detect(image).unwrap();
    let index = rig
        .targets
        .iter()
        .position(|t| t.name == rig.reference)
        .unwrap();
    detections.target_points(index, &rig.targets[index])
}

#[test]
fn a_camera_that_never_sees_the_board_is_placed_from_the_first_frame_by_calibrated_extrinsics() {
    let options = SahrOptions {
        seed: 516,
        occlude_one_marker: 0.0,
        view: ViewRanges {
            distance_m: (1.0, 1.3),
            ..ViewRanges::default()
        },
        ..SahrOptions::default()
    };
    let renderer = SahrRenderer::new(&options).unwrap();
    let rays = RayMap::new(renderer.camera()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let rig = two_camera_rig(&renderer, dir.path());
    let front_from_top = Pose::from_parts(
        Translation3::new(0.2, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -6f64.to_radians()),
    );
    // The calibration session: both cameras see the table board.
    let front_detector =
        charuco::RigDetector::new(&rig, "front", DetectorParams::default()).unwrap();
    let top_detector = charuco::RigDetector::new(&rig, "top", DetectorParams::default()).unwrap();
    let mut session = Vec::new();
    for frame in 0..6u64 {
        let setup = renderer.frame_setup(frame).unwrap();
        let table_from_top = setup.table_from_front * front_from_top;
        let front = mat_of(
            &render(
                &setup.scene,
                &rays,
                &setup.table_from_front,
                &setup.settings,
            )
            .unwrap(),
        );
        let top = mat_of(&render(&setup.scene, &rays, &table_from_top, &setup.settings).unwrap());
        session.push(calib::SyncedFrame {
            name: format!("frame {frame}"),
            views: vec![
                calib::ExtrinsicsView {
                    camera: "front".into(),
                    points: board_points(&front_detector, &rig, &front),
                },
                calib::ExtrinsicsView {
                    camera: "top".into(),
                    points: board_points(&top_detector, &rig, &top),
                },
            ],
        });
    }
    let cameras = vec![
        ("front".to_string(), *front_detector.camera()),
        ("top".to_string(), *top_detector.camera()),
    ];
    let extrinsics =
        calib::calibrate_extrinsics(&session, &cameras, &calib::ExtrinsicsOptions::default())
            .unwrap();
    let front_from_top_estimate = extrinsics
        .cameras
        .iter()
        .find(|c| c.camera == "top")
        .unwrap()
        .reference_from_camera;
    let calibration_error_mm =
        1e3 * geometry::translation_error_m(&front_from_top, &front_from_top_estimate.pose);
    eprintln!("front_from_top calibrated {calibration_error_mm:.3} mm from truth");
    assert!(calibration_error_mm < 0.5);

    // Tracking: the top camera never sees the board, from the first frame.
    let mut relations = tracking::CameraRelations::default();
    relations.insert_known("front", "top", &front_from_top_estimate);
    let mut tracker = RigTracker::new(rig, DetectorParams::default())
        .unwrap()
        .with_camera_relations(relations);
    for frame in 10..13u64 {
        let setup = renderer.frame_setup(frame).unwrap();
        let table_from_top = setup.table_from_front * front_from_top;
        let front = mat_of(
            &render(
                &setup.scene,
                &rays,
                &setup.table_from_front,
                &setup.settings,
            )
            .unwrap(),
        );
        let top_scene = without(&setup.scene, "table");
        let top = mat_of(&render(&top_scene, &rays, &table_from_top, &setup.settings).unwrap());
        let tracked = tracker.track(
            frame,
            frame as f64,
            &[("front".into(), &front), ("top".into(), &top)],
        );
        let placed = pose_of(&tracked.record, "top")
            .unwrap_or_else(|| panic!("frame {frame}: top not placed"));
        let error_mm =
            1e3 * geometry::translation_error_m(&table_from_top, &placed.estimate().unwrap().pose);
        eprintln!("frame {frame}: top placed through front, {error_mm:.3} mm from truth");
        assert_eq!(placed.cameras, vec!["front".to_string()]);
        assert!(error_mm < 2.0, "frame {frame}: {error_mm:.3} mm");
    }
}
