//! A camera the rig declares static (issue 12): its table pose fused over
//! time on a 720p view of a far board, against the same frames tracked one
//! by one; frames whose board is covered still placed; a bump detected
//! (board visible: its pose outside the fused one's χ²₆ 99.9 %; board
//! covered: every target moving at once) and never answered with the stale
//! pose.
#![allow(clippy::unwrap_used)]

use charuco::DetectorParams;
use datasets::presets::sahr::downscale_area;
use datasets::render::render;
use datasets::{RayMap, SahrOptions, SahrRenderer, ViewRanges};
use geometry::{Pose, Tangent6};
use tracking::RigTracker;

mod common;
use common::{mat_of, without};

const SIZE: (u32, u32) = (1280, 720);

fn rig_of(renderer: &SahrRenderer, dir: &std::path::Path, static_camera: bool) -> rig::Rig {
    let mut file = renderer.rig_file().unwrap();
    file.cameras[0].static_camera = static_camera;
    renderer
        .intrinsics()
        .write_opencv_yaml(&dir.join("front.yaml"))
        .unwrap();
    let path = dir.join(format!("rig_{static_camera}.toml"));
    file.write(&path).unwrap();
    let rig = rig::Rig::load(&path).unwrap();
    assert_eq!(rig.cameras[0].static_camera, static_camera);
    rig
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

#[test]
fn a_static_camera_is_fused_placed_without_its_board_and_restarted_by_a_bump() {
    let options = SahrOptions {
        seed: 1213,
        static_camera: true,
        output_size: Some(SIZE),
        view: ViewRanges {
            distance_m: (1.6, 1.8),
            ..ViewRanges::default()
        },
        ..SahrOptions::default()
    };
    let renderer = SahrRenderer::new(&options).unwrap();
    let rays = RayMap::new(renderer.render_camera()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut per_frame = RigTracker::new(
        rig_of(&renderer, dir.path(), false),
        DetectorParams::default(),
    )
    .unwrap();
    let mut fused = RigTracker::new(
        rig_of(&renderer, dir.path(), true),
        DetectorParams::default(),
    )
    .unwrap();
    let bump = Tangent6::new(0.015, -0.01, 0.005, 0.01, -0.005, 0.008);

    // Errors (mm) and NEES per child, per-frame and fused, over the frames
    // both trackers see the board in.
    let mut errors: std::collections::BTreeMap<String, [Vec<f64>; 2]> = Default::default();
    let mut nees: std::collections::BTreeMap<String, [Vec<f64>; 2]> = Default::default();
    for frame in 0..34u64 {
        let setup = renderer.frame_setup(frame).unwrap();
        // Frames 24–29: the camera was bumped; 30–33 bumped again, further.
        let table_from_front = match frame {
            0..=23 => setup.table_from_front,
            24..=29 => geometry::perturb(&setup.table_from_front, &bump),
            _ => geometry::perturb(&setup.table_from_front, &(bump * 2.5)),
        };
        // Frames 20–23 and 30–33: the board is covered.
        let board_covered = (20..=23).contains(&frame) || frame >= 30;
        let scene = if board_covered {
            without(&setup.scene, "table")
        } else {
            setup.scene.clone()
        };
        let image = downscale_area(
            &render(&scene, &rays, &table_from_front, &setup.settings).unwrap(),
            SIZE,
        )
        .unwrap();
        let image = mat_of(&image);
        let images = [("front".to_string(), &image)];
        let one = per_frame.track(frame, frame as f64, &images);
        let both = fused.track(frame, frame as f64, &images);
        let truth = |child: &str| -> Option<Pose> {
            if child == "front" {
                return Some(table_from_front);
            }
            setup
                .targets
                .iter()
                .find(|(name, _)| name == child)
                .map(|(_, pose)| *pose)
        };
        let warnings: Vec<String> = both.warnings.iter().map(|w| w.to_string()).collect();
        let bumped = warnings.iter().any(|w| w.contains("static camera moved"));
        match frame {
            24 | 30 => assert!(bumped, "frame {frame}: the bump is reported: {warnings:?}"),
            _ => assert!(!bumped, "frame {frame}: no bump: {warnings:?}"),
        }
        if frame >= 30 {
            // Bumped while the board is covered: the stale pose would put
            // every target off; the camera is not placed instead.
            assert!(
                both.record.poses.iter().all(|pose| pose.child != "front"),
                "frame {frame}: a stale camera pose after a bump"
            );
            continue;
        }
        let camera = both
            .record
            .poses
            .iter()
            .find(|pose| pose.child == "front")
            .unwrap_or_else(|| {
                panic!("frame {frame}: the static camera is not placed: {warnings:?}")
            });
        if board_covered || (frame > 0 && frame != 24) {
            assert_eq!(
                camera.fused_cameras,
                vec!["front".to_string()],
                "frame {frame}"
            );
        } else {
            assert!(
                camera.fused_cameras.is_empty(),
                "frame {frame}: nothing fused yet"
            );
        }
        for (index, record) in [&one.record, &both.record].into_iter().enumerate() {
            for pose in &record.poses {
                let Some(true_pose) = truth(&pose.child) else {
                    panic!("frame {frame}: {} reported but not there", pose.child);
                };
                let estimate = pose.estimate().unwrap();
                let error_mm = 1e3 * geometry::translation_error_m(&true_pose, &estimate.pose);
                assert!(
                    error_mm < 10.0,
                    "frame {frame}: {} {error_mm:.2} mm off",
                    pose.child
                );
                if frame < 20 {
                    errors.entry(pose.child.clone()).or_default()[index].push(error_mm);
                    nees.entry(pose.child.clone()).or_default()[index]
                        .push(geometry::nees(&true_pose, &estimate).unwrap());
                }
            }
        }
        if board_covered {
            assert!(
                both.record
                    .poses
                    .iter()
                    .any(|pose| pose.child == "robot_right"),
                "frame {frame}: targets placed through the fused camera"
            );
        }
    }
    for (child, [one, both]) in &mut errors {
        let [one_nees, both_nees] = &nees[child];
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (one_median, both_median) = (median(one), median(both));
        eprintln!(
            "{child}: median {one_median:.3} mm per frame, {both_median:.3} mm fused; mean NEES {:.1} / {:.1} ({} / {} frames)",
            mean(one_nees),
            mean(both_nees),
            one.len(),
            both.len()
        );
        // The camera's frame-to-frame noise averages out; what one view
        // gets wrong every time (most of a static view's error) does not,
        // and a target's own corner noise is untouched.
        if child == "front" {
            assert!(both_median < one_median, "{child}: fusion did not help");
        } else {
            assert!(
                both_median <= 1.05 * one_median,
                "{child}: fusion made it worse"
            );
        }
        assert!(
            mean(both_nees) < 12.0,
            "{child}: fused covariance overconfident"
        );
    }
}
