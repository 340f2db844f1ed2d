//! The band on rendered top-camera scenes (band board markers, pegs, a red
//! band round changing pegs, occluding tools, blur, noise) against truth:
//! issue 3's bars.
#![allow(clippy::unwrap_used)]

use band_shape::{shape_error, ClosedLoop};
use charuco::DetectorParams;
use datasets::presets::band::{BandOptions, BandRenderer};
use nalgebra::Point2;
use opencv::core::Mat;
use opencv::imgproc;
use opencv::prelude::*;
use tracking::RigTracker;

fn bgr(image: &image::RgbImage) -> Mat {
    let (width, height) = image.dimensions();
    let rgb =
        Mat::new_rows_cols_with_data(height as i32, (width * 3) as i32, image.as_raw()).unwrap();
    let rgb = rgb.reshape(3, height as i32).unwrap().try_clone().unwrap();
    let mut bgr = Mat::default();
    imgproc::cvt_color(&rgb, &mut bgr, imgproc::COLOR_RGB2BGR, 0).unwrap();
    bgr
}

/// The scene's renderer, and a folder holding its camera's intrinsics.
fn scene(options: &BandOptions) -> (BandRenderer, tempfile::TempDir) {
    let renderer = BandRenderer::new(options).unwrap();
    let dir = tempfile::tempdir().unwrap();
    renderer
        .intrinsics()
        .write_opencv_yaml(&dir.path().join("top.yaml"))
        .unwrap();
    (renderer, dir)
}

/// A tracker of the rig `rig_text`, written beside the intrinsics in `dir`.
fn tracker_of(dir: &std::path::Path, rig_text: &str) -> RigTracker {
    std::fs::write(dir.join("rig.toml"), rig_text).unwrap();
    let rig = rig::Rig::load(&dir.join("rig.toml")).unwrap();
    RigTracker::new(rig, DetectorParams::default()).unwrap()
}

/// A loop of board points as the records and the truth write them.
fn loop_of(points: &[[f64; 2]]) -> ClosedLoop {
    ClosedLoop::counter_clockwise(points.iter().map(|p| Point2::new(p[0], p[1])).collect())
}

#[test]
fn rendered_band_scenes_meet_the_band_bars() {
    for seed in [4711, 2027] {
        let options = BandOptions {
            frames: 8,
            seed,
            ..BandOptions::default()
        };
        let worst = band_scene_meets_the_bars(&options, TipsGiven::No);
        assert!(worst <= 3.0, "seed {seed}: worst Hausdorff {worst:.2} mm");
    }
}

/// Grippers whose jaws have the band's colour: only the tips from the
/// robots' kinematics tell them from the band.
#[test]
fn band_coloured_gripper_jaws_are_masked_by_the_gripper_tips() {
    let options = BandOptions {
        frames: 8,
        seed: 98,
        tool_probability: 1.0,
        band_coloured_jaws: true,
        ..BandOptions::default()
    };
    let masked = band_scene_meets_the_bars(&options, TipsGiven::Yes);
    assert!(masked <= 3.0, "worst Hausdorff {masked:.2} mm");
}

/// Band-coloured rings on the table beside the board (issue 13): where the
/// band is cut by a peg or a tool, the intact ring beside the board is the
/// largest closed ring of band colour in view; before the band had to lie
/// on its board and round a peg, it was reported as the band 350–480 mm
/// off in 10 of 11 frames of this scene.
#[test]
fn band_coloured_rings_beside_the_board_are_never_the_band() {
    let options = BandOptions {
        frames: 8,
        seed: 5150,
        band_coloured_clutter: 3,
        ..BandOptions::default()
    };
    let worst = band_scene_meets_the_bars(&options, TipsGiven::No);
    assert!(worst <= 3.0, "worst Hausdorff {worst:.2} mm");
}

/// A gripper pulls the band outward off a run between two pegs, deeper
/// each frame, its palm hiding the apex (issue 13): the two runs entering
/// the gripper pin the apex, with and without the gripper tips given
/// (before the apex was bridged: 21.4 mm off, reported tracked).
#[test]
fn a_band_pulled_out_by_a_gripper_hiding_the_apex_meets_the_bars() {
    // Seed 6101 pulls beside a peg: the peg becomes a reflex corner of the
    // band and one run into the gripper is hidden whole.
    for seed in [6100, 6101] {
        let options = BandOptions {
            frames: 12,
            frames_per_shape: 6,
            seed,
            band_pull: true,
            tool_probability: 0.0,
            ..BandOptions::default()
        };
        for tips in [TipsGiven::No, TipsGiven::Yes] {
            let worst = band_scene_meets_the_bars(&options, tips);
            assert!(worst <= 3.0, "seed {seed}: worst Hausdorff {worst:.2} mm");
        }
    }
}

/// A saturated salmon board near the band's hue, lit differently in every
/// frame (issue 13): the board is never taken for the band.
#[test]
fn a_band_on_a_saturated_board_in_changing_light_meets_the_bars() {
    let options = BandOptions {
        frames: 8,
        seed: 7100,
        board_colour: [1.0, 0.55, 0.45],
        gain_range: (120.0, 240.0),
        ..BandOptions::default()
    };
    let worst = band_scene_meets_the_bars(&options, TipsGiven::No);
    assert!(worst <= 3.0, "worst Hausdorff {worst:.2} mm");
}

/// The band re-wrapped round one more peg between two frames of a static
/// camera (issue 13): most of the loop stays where it was, the stretch
/// that moved lies 10–30 mm off the last loop, beyond where following
/// looks. Bridged as hidden it would be a chord across the new corner;
/// the band-coloured stroke the followed loop does not explain sends the
/// tracker to find the band afresh.
#[test]
fn a_band_rewrapped_round_one_more_peg_is_found_afresh() {
    let shape = |names: &[&str]| names.iter().map(|name| (*name).to_string()).collect();
    for seed in [8100, 8101] {
        let options = BandOptions {
            frames: 6,
            seed,
            static_camera: true,
            shapes: vec![
                shape(&["C", "M", "J", "F"]),
                shape(&["C", "M", "J", "A", "F"]),
            ],
            frames_per_shape: 1,
            tool_probability: 0.0,
            ..BandOptions::default()
        };
        let worst = band_scene_meets_the_bars(&options, TipsGiven::No);
        assert!(worst <= 3.0, "seed {seed}: worst Hausdorff {worst:.2} mm");
    }
}

/// A pull beside peg A whose apex the palm hides, where the straight run
/// back out of the palm is a 4-node island (seed 9411, never used for
/// tuning; issue 13): the hidden stretch is bridged as a chord that misses
/// the apex by up to 17 mm. It is reported with a σ that reaches the corner
/// the ends' headings make: no node more than 3 mm off lies outside its 2σ.
#[test]
fn a_missed_pulled_apex_is_reported_with_a_sigma_that_covers_it() {
    let options = BandOptions {
        frames: 12,
        frames_per_shape: 6,
        seed: 9411,
        band_pull: true,
        tool_probability: 0.0,
        ..BandOptions::default()
    };
    let (renderer, dir) = scene(&options);
    let mut tracker = tracker_of(dir.path(), &renderer.rig_toml());
    let mut farthest_mm: f64 = 0.0;
    // The shape's first frame is found afresh, the next two followed.
    for frame in 6..=8u64 {
        let rendered = renderer.render_frame(frame).unwrap();
        let image = bgr(&rendered.image);
        let result = tracker.track_with_gripper_tips(
            frame,
            frame as f64,
            &[("top".to_string(), &image)],
            &[],
        );
        let band = result.record.band.unwrap();
        assert_eq!(band.status, "tracked", "frame {frame}");
        let truth = loop_of(&rendered.truth.centreline);
        for (point, covariance) in band.points.iter().zip(&band.covariance) {
            let off = truth.distance_to(&Point2::new(point[0], point[1]));
            let sigma = covariance[0].max(covariance[2]).sqrt();
            farthest_mm = farthest_mm.max(1e3 * off);
            assert!(
                off <= 3e-3 || off <= 2.0 * sigma,
                "frame {frame}: a node {:.1} mm off with σ {:.1} mm",
                1e3 * off,
                1e3 * sigma
            );
        }
    }
    eprintln!("farthest node {farthest_mm:.1} mm off, every one beyond 3 mm within its 2σ");
}

/// A static top camera (`static = true`) whose board markers a tool
/// covers in one frame (issue 13): the band is still found on the board
/// the camera's fused pose places; without `static` that frame is lost.
#[test]
fn a_static_band_camera_places_the_band_when_its_markers_are_covered() {
    let options = BandOptions {
        frames: 4,
        seed: 8200,
        static_camera: true,
        tool_probability: 0.0,
        ..BandOptions::default()
    };
    let (renderer, dir) = scene(&options);
    let covered_frame = 3u64;
    for declared_static in [true, false] {
        // The renderer declares its static camera; the same rig without it.
        let mut rig_text = renderer.rig_toml();
        assert!(rig_text.contains("static = true"));
        if !declared_static {
            rig_text = rig_text.replacen("static = true\n", "", 1);
        }
        let mut tracker = tracker_of(dir.path(), &rig_text);
        for frame in 0..u64::from(options.frames) {
            let rendered = renderer.render_frame(frame).unwrap();
            let mut image = bgr(&rendered.image);
            if frame == covered_frame {
                // A grey tool over each corner marker of the 0.40 m square.
                let camera = renderer.intrinsics().camera_model();
                let top_from_board = rendered.setup.board_from_top.inverse();
                for (x, y) in [(0.2, 0.2), (-0.2, 0.2), (-0.2, -0.2), (0.2, -0.2)] {
                    let centre = camera
                        .project(&(top_from_board * nalgebra::Point3::new(x, y, 0.0)))
                        .unwrap();
                    let rim = camera
                        .project(&(top_from_board * nalgebra::Point3::new(x + 0.045, y, 0.0)))
                        .unwrap();
                    imgproc::circle(
                        &mut image,
                        opencv::core::Point::new(centre.x as i32, centre.y as i32),
                        (rim - centre).norm() as i32,
                        opencv::core::Scalar::new(90.0, 90.0, 95.0, 0.0),
                        -1,
                        imgproc::LINE_8,
                        0,
                    )
                    .unwrap();
                }
            }
            let result = tracker.track_with_gripper_tips(
                frame,
                frame as f64,
                &[("top".to_string(), &image)],
                &[],
            );
            let band = result.record.band.unwrap();
            if frame != covered_frame {
                assert_eq!(band.status, "tracked", "frame {frame}");
                continue;
            }
            if !declared_static {
                assert_eq!(
                    band.status, "lost",
                    "no marker in view, nothing to place the board"
                );
                continue;
            }
            assert_eq!(band.status, "tracked", "placed by the fused camera");
            let ours = loop_of(&band.points);
            let truth = loop_of(&rendered.truth.centreline);
            let error = shape_error(&ours, &truth).unwrap();
            eprintln!("covered markers, placed by the fused camera: {error:?}");
            assert!(error.hausdorff_mm < 3.0 && error.iou > 0.98, "{error:?}");
        }
    }
}

#[derive(Clone, Copy, PartialEq)]
enum TipsGiven {
    Yes,
    No,
}

/// Tracks the scene, asserts the bars and returns the worst Hausdorff, mm.
fn band_scene_meets_the_bars(options: &BandOptions, tips_given: TipsGiven) -> f64 {
    let seed = options.seed;
    let (renderer, dir) = scene(options);
    let mut tracker = tracker_of(dir.path(), &renderer.rig_toml());
    let pegs = tracker.rig().band.as_ref().unwrap().pegs.clone();
    let (mut tracked_frames, mut peg_checks, mut peg_right) = (0, 0, 0);
    let (mut within, mut nodes) = (0usize, 0usize);
    let mut worst_mean: f64 = 0.0;
    let mut worst_hausdorff: f64 = 0.0;
    let mut worst_iou: f64 = 1.0;
    for frame in 0..u64::from(options.frames) {
        let rendered = renderer.render_frame(frame).unwrap();
        let truth = &rendered.truth;
        let image = bgr(&rendered.image);
        let tips = match tips_given {
            TipsGiven::Yes => rendered.setup.tool_tips.clone(),
            TipsGiven::No => Vec::new(),
        };
        let result = tracker.track_with_gripper_tips(
            frame,
            frame as f64,
            &[("top".to_string(), &image)],
            &tips,
        );
        let band = result.record.band.unwrap();
        if band.status != "tracked" {
            eprintln!(
                "frame {frame}: lost (visible {:.2}): {:?}",
                truth.visible_fraction, result.warnings
            );
            continue;
        }
        tracked_frames += 1;
        let ours = loop_of(&band.points);
        let true_loop = loop_of(&truth.centreline);
        let error = shape_error(&ours, &true_loop).unwrap();
        if error.hausdorff_mm > 3.0 {
            // Where it is off, for whoever has to look into it.
            let farthest = |from: &ClosedLoop, to: &ClosedLoop| {
                from.points_in_board
                    .iter()
                    .map(|p| (to.distance_to(p), *p))
                    .fold(
                        (0.0, Point2::origin()),
                        |a, b| if b.0 > a.0 { b } else { a },
                    )
            };
            eprintln!(
                "frame {frame}: farthest of ours from the truth {:?}, of the truth from ours {:?}",
                farthest(&ours, &true_loop),
                farthest(&true_loop, &ours)
            );
        }
        for (point, covariance) in band.points.iter().zip(&band.covariance) {
            let distance = true_loop.distance_to(&Point2::new(point[0], point[1]));
            nodes += 1;
            if distance <= 2.0 * covariance[0].max(covariance[2]).sqrt() {
                within += 1;
            }
        }
        for peg in &pegs {
            peg_checks += 2;
            peg_right += usize::from(
                band.pegs_inside.contains(&peg.name) == truth.pegs_inside.contains(&peg.name),
            );
            peg_right += usize::from(
                band.pegs_touched.contains(&peg.name) == truth.pegs_touched.contains(&peg.name),
            );
        }
        eprintln!(
            "frame {frame}: visible {:.2}, mean {:.3} mm, Hausdorff {:.2} mm, IoU {:.4}, touched {:?} (truth {:?})",
            truth.visible_fraction, error.mean_mm, error.hausdorff_mm, error.iou, band.pegs_touched, truth.pegs_touched
        );
        worst_mean = worst_mean.max(error.mean_mm);
        worst_hausdorff = worst_hausdorff.max(error.hausdorff_mm);
        worst_iou = worst_iou.min(error.iou);
    }
    let peg_share = peg_right as f64 / peg_checks.max(1) as f64;
    let coverage = within as f64 / nodes.max(1) as f64;
    eprintln!(
        "{tracked_frames} of {} frames tracked; worst mean {worst_mean:.3} mm, Hausdorff {worst_hausdorff:.2} mm, IoU {worst_iou:.4}; peg states right {:.1} %; {:.0} % of nodes within 2σ",
        options.frames,
        100.0 * peg_share,
        100.0 * coverage
    );
    assert_eq!(tracked_frames, options.frames, "seed {seed}");
    assert!(
        worst_mean <= 0.5 && worst_iou >= 0.98,
        "mean {worst_mean:.3} mm, IoU {worst_iou:.4}"
    );
    assert!(peg_share >= 0.99);
    assert!(coverage >= 0.9);
    worst_hausdorff
}
