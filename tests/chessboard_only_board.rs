//! The table board placed by its chessboard alone (issue 12): far, oblique
//! 720p views in which OpenCV 4.6 reads at most one board marker (code
//! cells of one or two pixels) while the black squares are plain. The board must be placed where the truth puts it; a plain
//! chessboard of the same size must not be taken for it.

#![allow(clippy::unwrap_used)]

mod common;

use charuco::{DetectorParams, RigDetector, TargetOutcome};
use common::mat_of;
use common::opencv_reference::opencv_rig_markers;
use datasets::presets::sahr::ViewRanges;
use datasets::{SahrOptions, SahrRenderer};
use opencv::core::{Point, Scalar, Vector};
use opencv::prelude::*;
use rig::CharucoLayout;

/// The far 720p scenes of the resolution table (BENCHMARKS.md) and the
/// frames of each that no board marker can be read in.
const SCENES: [(u64, bool, [u64; 2]); 2] = [(9100, false, [11, 25]), (9101, true, [3, 14])];

fn far_720p_renderer(seed: u64, distortion: bool) -> SahrRenderer {
    renderer_at(seed, distortion, (1280, 720), Some((1.6, 1.8)))
}

/// The scenes of the resolution table: `render --preset sahr --frames 40
/// --layout opencv --resolution WxH [--distance 1.6:1.8] [--distortion]`.
fn renderer_at(
    seed: u64,
    distortion: bool,
    size: (u32, u32),
    distance_m: Option<(f64, f64)>,
) -> SahrRenderer {
    let defaults = SahrOptions::default();
    let options = SahrOptions {
        frames: 40,
        seed,
        distortion,
        layout: CharucoLayout::OpenCv,
        output_size: Some(size),
        view: ViewRanges {
            distance_m: distance_m.unwrap_or(defaults.view.distance_m),
            ..defaults.view
        },
        ..defaults
    };
    SahrRenderer::new(&options).unwrap()
}

fn rig_of(renderer: &SahrRenderer, dir: &std::path::Path) -> rig::Rig {
    renderer
        .intrinsics()
        .write_opencv_yaml(&dir.join("front.yaml"))
        .unwrap();
    renderer
        .rig_file()
        .unwrap()
        .write(&dir.join("rig.toml"))
        .unwrap();
    rig::Rig::load(&dir.join("rig.toml")).unwrap()
}

/// Translation (mm) and rotation (degrees) between two poses.
fn pose_error(found: &geometry::Pose, truth: &geometry::Pose) -> (f64, f64) {
    let difference = found.inverse() * truth;
    (
        1e3 * (found.translation.vector - truth.translation.vector).norm(),
        difference.rotation.angle().to_degrees(),
    )
}

#[test]
fn a_far_oblique_board_without_readable_markers_is_placed_by_its_chessboard() {
    let dir = tempfile::tempdir().unwrap();
    for (seed, distortion, frames) in SCENES {
        let renderer = far_720p_renderer(seed, distortion);
        let scene_dir = dir.path().join(seed.to_string());
        std::fs::create_dir_all(&scene_dir).unwrap();
        let rig = rig_of(&renderer, &scene_dir);
        let board = rig.targets.iter().position(|t| t.name == "table").unwrap();
        let detector = RigDetector::new(&rig, "front", DetectorParams::default()).unwrap();
        for frame in frames {
            let rendered = renderer.render_frame(frame).unwrap();
            let mat = mat_of(&rendered.image);
            // The condition: OpenCV reads at most one of the board's
            // markers (one alone cannot place a board: its pose flips).
            let opencv_board_markers = opencv_rig_markers(&mat, &rig, "front")
                .keys()
                .filter(|(target, _)| *target == board)
                .count();
            assert!(opencv_board_markers <= 1, "seed {seed} frame {frame}");
            let detected = detector.detect(&mat).unwrap();
            let TargetOutcome::Pose(estimate) = &detected.targets[board].outcome else {
                panic!(
                    "seed {seed} frame {frame}: board not placed ({:?})",
                    detected.targets[board].outcome
                );
            };
            // The board is the table frame.
            let front_from_table_truth = rendered.setup.table_from_front.inverse();
            let (translation_mm, rotation_deg) =
                pose_error(&estimate.camera_from_target.pose, &front_from_table_truth);
            eprintln!(
                "seed {seed} frame {frame}: {} corners, {translation_mm:.2} mm, {rotation_deg:.3}°, σ {:.2} mm",
                detected.targets[board].charuco_corners.len(),
                1e3 * estimate
                    .camera_from_target
                    .covariance
                    .fixed_view::<3, 3>(0, 0)
                    .trace()
                    .sqrt()
            );
            // σ is about half a millimetre at 1.7 m with 20-px squares.
            assert!(
                translation_mm < 1.5,
                "seed {seed} frame {frame}: {translation_mm:.2} mm"
            );
            assert!(
                rotation_deg < 0.2,
                "seed {seed} frame {frame}: {rotation_deg:.3}°"
            );
        }
    }
}

#[test]
fn a_plain_chessboard_of_the_boards_size_is_not_the_board() {
    let dir = tempfile::tempdir().unwrap();
    let (seed, distortion, frames) = SCENES[1];
    let renderer = far_720p_renderer(seed, distortion);
    let rig = rig_of(&renderer, dir.path());
    let board = rig.targets.iter().position(|t| t.name == "table").unwrap();
    let camera = rig.camera("front").unwrap().intrinsics.camera_model();
    let detector = RigDetector::new(&rig, "front", DetectorParams::default()).unwrap();
    let rendered = renderer.render_frame(frames[0]).unwrap();
    let mut mat = mat_of(&rendered.image);
    // Paint every marker over with the white of the board's gaps: the black
    // squares stay exactly as they were.
    let front_from_table = rendered.setup.table_from_front.inverse();
    let mut white = 0u8;
    let mut outlines = Vec::new();
    for marker in renderer.targets()[board].markers() {
        let pixels: Vec<Point> = marker
            .corners_in_target
            .iter()
            .map(|corner| {
                let pixel = camera.project(&(front_from_table * corner)).unwrap();
                Point::new(pixel.x.round() as i32, pixel.y.round() as i32)
            })
            .collect();
        // The brightest pixel round the marker: the white gap or a white
        // code cell.
        let (x0, x1) = (
            pixels.iter().map(|p| p.x).min().unwrap(),
            pixels.iter().map(|p| p.x).max().unwrap(),
        );
        let (y0, y1) = (
            pixels.iter().map(|p| p.y).min().unwrap(),
            pixels.iter().map(|p| p.y).max().unwrap(),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                white = white.max(*mat.at_2d::<u8>(y, x).unwrap());
            }
        }
        outlines.push(Vector::<Point>::from_iter(pixels));
    }
    for outline in &outlines {
        opencv::imgproc::fill_convex_poly(
            &mut mat,
            outline,
            Scalar::all(f64::from(white)),
            opencv::imgproc::LINE_8,
            0,
        )
        .unwrap();
    }
    let detected = detector.detect(&mat).unwrap();
    assert!(
        !matches!(detected.targets[board].outcome, TargetOutcome::Pose(_)),
        "a plain chessboard was taken for the ChArUco board"
    );
}

#[test]
fn a_far_board_whose_markers_fit_its_planar_flip_is_never_placed_flipped() {
    // Frames of the resolution table's second set of seeds whose grown
    // corners once fitted the flip better (0.46–0.49 px) than the truth
    // (0.62–0.67 px): the camera 88° turned and 2.2 m off, and 7° and
    // 217 mm off.
    let cases = [
        (9301u64, true, (960, 540), Some((1.6, 1.8)), 15u64),
        (9310, false, (1280, 720), None, 13),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (seed, distortion, size, distance, frame) in cases {
        let renderer = renderer_at(seed, distortion, size, distance);
        let scene_dir = dir.path().join(seed.to_string());
        std::fs::create_dir_all(&scene_dir).unwrap();
        let rig = rig_of(&renderer, &scene_dir);
        let board = rig.targets.iter().position(|t| t.name == "table").unwrap();
        let detector = RigDetector::new(&rig, "front", DetectorParams::default()).unwrap();
        let rendered = renderer.render_frame(frame).unwrap();
        let detected = detector.detect(&mat_of(&rendered.image)).unwrap();
        let front_from_table_truth = rendered.setup.table_from_front.inverse();
        match &detected.targets[board].outcome {
            TargetOutcome::Pose(estimate) => {
                let (translation_mm, rotation_deg) =
                    pose_error(&estimate.camera_from_target.pose, &front_from_table_truth);
                eprintln!("seed {seed} frame {frame}: {translation_mm:.2} mm, {rotation_deg:.3}°");
                assert!(
                    translation_mm < 3.0 && rotation_deg < 0.3,
                    "seed {seed} frame {frame}: the board is {translation_mm:.1} mm and {rotation_deg:.1}° off"
                );
            }
            // Refusing is right where the answer would be wrong; these
            // frames are placed today (by the chessboard).
            other => panic!("seed {seed} frame {frame}: board not placed ({other:?})"),
        }
    }
}
