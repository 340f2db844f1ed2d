//! Two rigidly mounted cameras: both placed from the table board, targets
//! fused, the relation learned while both see the board, and a target seen
//! only by a camera that cannot see the board still placed through it.
#![allow(clippy::unwrap_used)]

use charuco::DetectorParams;
use datasets::render::render;
use datasets::scene::Scene;
use datasets::{RayMap, SahrOptions, SahrRenderer, ViewRanges};
use geometry::Pose;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use opencv::core::Mat;
use opencv::prelude::*;
use tracking::RigTracker;

fn mat_of(image: &image::GrayImage) -> Mat {
    let (width, height) = image.dimensions();
    Mat::new_rows_cols_with_data(height as i32, width as i32, image.as_raw())
        .unwrap()
        .try_clone()
        .unwrap()
}

fn without(scene: &Scene, target: &str) -> Scene {
    Scene {
        objects: scene
            .objects
            .iter()
            .filter(|object| object.carries.as_deref() != Some(target))
            .cloned()
            .collect(),
    }
}

/// The rig of the renderer with a second camera `top` of the same intrinsics.
fn two_camera_rig(renderer: &SahrRenderer, dir: &std::path::Path) -> rig::Rig {
    let mut file = renderer.rig_file().unwrap();
    file.cameras.push(rig::CameraEntry {
        name: "top".into(),
        intrinsics: "front.yaml".into(),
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
