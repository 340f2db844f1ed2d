//! End-to-end checks of the SAHR preset: rendered markers are where the
//! truth says (checked with OpenCV's own detector), visibility counts,
//! determinism, and the files `write_scene` produces.

use std::collections::BTreeMap;

use datasets::{
    render_sahr_frame, write_scene, CameraModel, SahrFrame, SahrOptions, SahrRenderer, TruthFrame,
    ViewRanges,
};
use geometry::Pose;
use image::GrayImage;
use nalgebra::{Point2, Point3};
use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use rig::{FrameRecord, TargetSpec};

/// A clear, sharp, noiseless, undistorted view.
fn clean_options() -> SahrOptions {
    SahrOptions {
        seed: 11,
        distortion: false,
        psf_sigma_px: Some(0.0),
        sensor_noise: false,
        view: ViewRanges {
            distance_m: (1.2, 1.2),
            elevation_deg: (65.0, 65.0),
            azimuth_deg: (90.0, 90.0),
            roll_deg: 3.0,
            look_at: [0.5, 0.1],
            look_at_jitter_m: [0.0, 0.0],
        },
        ..SahrOptions::default()
    }
}

/// The same, close to the table board.
fn board_options() -> SahrOptions {
    let mut options = clean_options();
    options.view.distance_m = (0.6, 0.6);
    options.view.elevation_deg = (70.0, 70.0);
    options.view.look_at = [0.144, 0.096];
    options
}

/// Everything in view: all four targets, from further away.
fn wide_options() -> SahrOptions {
    SahrOptions {
        seed: 5,
        view: ViewRanges {
            distance_m: (1.75, 1.75),
            elevation_deg: (62.0, 62.0),
            azimuth_deg: (90.0, 90.0),
            roll_deg: 0.0,
            look_at: [0.15, 0.15],
            look_at_jitter_m: [0.0, 0.0],
        },
        ..SahrOptions::default()
    }
}

fn to_mat(image: &GrayImage) -> Mat {
    let rows = image.height() as i32;
    let cols = image.width() as i32;
    Mat::new_rows_cols_with_data(rows, cols, image.as_raw())
        .expect("wraps the image")
        .try_clone()
        .expect("copies")
}

/// How OpenCV 4.6's detector must be tuned to read the benchmark's prints
/// (defaults otherwise, always with sub-pixel corner refinement).
#[derive(Clone, Copy)]
struct Tuning {
    /// `cornerRefinementWinSize`. The default (5) pulls a ChArUco marker's
    /// corners onto the chessboard corner 2.75 mm away (≈ 6 px per axis in
    /// the board view).
    refinement_window: i32,
    /// `minMarkerDistanceRate`. With the default (0.05 of the perimeter), the
    /// benchmark's 10.5 mm white card margin around a 140 mm marker makes the
    /// card's outline and the marker "too close" candidates, and OpenCV keeps
    /// the card and loses the marker.
    min_marker_distance_rate: f64,
}

const BOARD_TUNING: Tuning = Tuning {
    refinement_window: 4,
    min_marker_distance_rate: 0.05,
};
const CARD_TUNING: Tuning = Tuning {
    refinement_window: 5,
    min_marker_distance_rate: 0.01,
};

fn tuning_for(target: &str) -> Tuning {
    if target == "table" {
        BOARD_TUNING
    } else {
        CARD_TUNING
    }
}

/// OpenCV's detections of `dictionary` with sub-pixel corner refinement; of
/// several detections of one id (OpenCV 4.6 can report a marker's outline
/// and a contour a few pixels inside it), the largest.
fn detect(
    image: &GrayImage,
    dictionary: &rig::Dictionary,
    tuning: Tuning,
) -> BTreeMap<i32, Vec<[f64; 2]>> {
    let dict = opencv::aruco::get_predefined_dictionary_i32(dictionary.opencv_id).expect("dict");
    let mut parameters = opencv::aruco::DetectorParameters::create().expect("parameters");
    parameters.set_corner_refinement_method(opencv::aruco::CORNER_REFINE_SUBPIX);
    parameters.set_corner_refinement_win_size(tuning.refinement_window);
    parameters.set_min_marker_distance_rate(tuning.min_marker_distance_rate);
    parameters.set_corner_refinement_min_accuracy(0.001);
    parameters.set_corner_refinement_max_iterations(100);
    let mut corners: Vector<Vector<Point2f>> = Vector::new();
    let mut ids: Vector<i32> = Vector::new();
    let mut rejected: Vector<Vector<Point2f>> = Vector::new();
    opencv::aruco::detect_markers(
        &to_mat(image),
        &dict,
        &mut corners,
        &mut ids,
        &parameters,
        &mut rejected,
    )
    .expect("detects");
    let perimeter = |quad: &[[f64; 2]]| -> f64 {
        (0..4)
            .map(|k| {
                let (a, b) = (quad[k], quad[(k + 1) % 4]);
                (a[0] - b[0]).hypot(a[1] - b[1])
            })
            .sum()
    };
    let mut found: BTreeMap<i32, Vec<[f64; 2]>> = BTreeMap::new();
    for (id, quad) in ids.iter().zip(corners.iter()) {
        let quad: Vec<[f64; 2]> = quad
            .iter()
            .map(|p| [f64::from(p.x), f64::from(p.y)])
            .collect();
        let larger = found
            .get(&id)
            .is_none_or(|existing| perimeter(&quad) > perimeter(existing));
        if larger {
            found.insert(id, quad);
        }
    }
    found
}

/// The true image positions of every marker corner of `target`.
fn projected_corners(
    camera: &CameraModel,
    table_from_camera: &Pose,
    target: &TargetSpec,
    table_from_target: &Pose,
) -> BTreeMap<i32, Vec<Point2<f64>>> {
    let camera_from_target = table_from_camera.inverse() * table_from_target;
    target
        .markers()
        .iter()
        .map(|marker| {
            let corners = marker
                .corners_in_target
                .iter()
                .map(|corner| {
                    camera
                        .project(&(camera_from_target * corner))
                        .expect("in front")
                })
                .collect();
            (marker.id as i32, corners)
        })
        .collect()
}

fn target_pose(frame: &SahrFrame, name: &str) -> Pose {
    frame
        .setup
        .targets
        .iter()
        .find(|(target, _)| target == name)
        .map(|(_, pose)| *pose)
        .expect("target present")
}

/// Worst corner distance between detections and truth, and how many markers
/// were compared.
fn worst_corner_error(
    renderer: &SahrRenderer,
    frame: &SahrFrame,
    target_name: &str,
) -> (f64, usize, BTreeMap<i32, Vec<[f64; 2]>>) {
    let target = renderer
        .targets()
        .iter()
        .find(|target| target.name == target_name)
        .expect("target");
    let detected = detect(&frame.image, &target.dictionary, tuning_for(target_name));
    let truth = projected_corners(
        renderer.camera(),
        &frame.setup.table_from_front,
        target,
        &target_pose(frame, target_name),
    );
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    for (id, quad) in &detected {
        let Some(expected) = truth.get(id) else {
            continue;
        };
        compared += 1;
        for (found, expected) in quad.iter().zip(expected) {
            worst = worst.max((Point2::new(found[0], found[1]) - expected).norm());
        }
    }
    (worst, compared, detected)
}

#[test]
fn board_markers_render_where_the_truth_projects_them() {
    let options = board_options();
    let renderer = SahrRenderer::new(&options).expect("renderer");
    let frame = renderer.render_frame(0).expect("frame");
    assert_eq!(
        frame.truth.visibility["table"], 27,
        "the whole board is in view"
    );
    let (worst, compared, detected) = worst_corner_error(&renderer, &frame, "table");
    println!("table: {compared} markers, worst corner error {worst:.3} px");
    assert!(
        compared >= 20,
        "only {compared} of 27 board markers detected"
    );
    assert!(
        detected.keys().all(|id| (0..27).contains(id)),
        "{:?}",
        detected.keys()
    );
    assert!(worst < 0.3, "board corner error {worst} px");
}

#[test]
fn robot_right_markers_render_where_the_truth_projects_them() {
    let options = clean_options();
    let renderer = SahrRenderer::new(&options).expect("renderer");
    let frame = renderer.render_frame(0).expect("frame");
    assert_eq!(frame.truth.visibility["robot_right"], 4);
    let (worst, compared, detected) = worst_corner_error(&renderer, &frame, "robot_right");
    println!("robot_right: {compared} markers, worst corner error {worst:.3} px");
    for id in 0..4 {
        assert!(
            detected.contains_key(&id),
            "robot_right marker {id} not found"
        );
    }
    assert_eq!(compared, 4);
    assert!(worst < 0.3, "robot_right corner error {worst} px");
}

#[test]
fn distorted_blurred_noisy_board_still_renders_where_the_truth_projects_it() {
    let options = SahrOptions {
        distortion: true,
        psf_sigma_px: Some(0.7),
        sensor_noise: true,
        seed: 11,
        ..board_options()
    };
    let renderer = SahrRenderer::new(&options).expect("renderer");
    assert!(!renderer.camera().is_pinhole());
    let frame = renderer.render_frame(0).expect("frame");
    let (worst, compared, _) = worst_corner_error(&renderer, &frame, "table");
    println!(
        "distortion {:?}: {compared} board markers, worst corner error {worst:.3} px",
        renderer.intrinsics().distortion
    );
    assert!(compared >= 20, "only {compared} board markers detected");
    assert!(worst < 0.5, "board corner error {worst} px");
}

#[test]
fn an_occluder_card_hides_exactly_one_marker() {
    let clear = render_sahr_frame(&wide_options(), 0).expect("frame");
    let covered = render_sahr_frame(
        &SahrOptions {
            occlude_one_marker: 1.0,
            ..wide_options()
        },
        0,
    )
    .expect("frame");
    assert_eq!(clear.setup.table_from_front, covered.setup.table_from_front);
    println!(
        "clear {:?}, covered {:?}",
        clear.truth.visibility, covered.truth.visibility
    );
    println!("occluded {:?}", covered.setup.occluded);
    assert!(clear.setup.occluded.is_empty());
    for name in ["robot_right", "robot_left", "watch"] {
        assert_eq!(clear.truth.visibility[name], 4, "{name} fully in view");
        assert!(covered
            .setup
            .occluded
            .iter()
            .any(|(target, _)| target == name));
        assert_eq!(
            covered.truth.visibility[name], 3,
            "{name} with one marker covered"
        );
    }
    assert_eq!(
        covered.truth.visibility["table"],
        clear.truth.visibility["table"]
    );
    // OpenCV no longer finds the covered robot_right marker.
    let (_, id) = covered
        .setup
        .occluded
        .iter()
        .find(|(target, _)| target == "robot_right")
        .expect("covered");
    let dictionary = rig::Dictionary::from_name("DICT_4X4_250").expect("known");
    let detected = detect(&covered.image, &dictionary, CARD_TUNING);
    assert!(
        !detected.contains_key(&(*id as i32)),
        "covered marker {id} still detected"
    );
    assert!(detected.len() >= 3, "{:?}", detected.keys());
}

#[test]
fn same_seed_gives_the_same_bytes_and_another_seed_does_not() {
    let options = SahrOptions {
        distortion: true,
        occlude_one_marker: 0.5,
        ..SahrOptions::default()
    };
    let a = render_sahr_frame(&options, 1).expect("frame");
    let b = render_sahr_frame(&options, 1).expect("frame");
    assert_eq!(a.image.as_raw(), b.image.as_raw());
    assert_eq!(a.truth, b.truth);
    let c = render_sahr_frame(
        &SahrOptions {
            seed: 1,
            ..options.clone()
        },
        1,
    )
    .expect("frame");
    assert_ne!(a.image.as_raw(), c.image.as_raw());
    assert_ne!(a.truth.record.poses, c.truth.record.poses);
    let d = render_sahr_frame(&options, 2).expect("frame");
    assert_ne!(a.truth.record.poses, d.truth.record.poses);
}

#[test]
fn static_camera_changes_only_the_noise() {
    let options = SahrOptions {
        static_camera: true,
        image_width: 640,
        image_height: 360,
        focal_px: (480.0, 480.0),
        ..SahrOptions::default()
    };
    let renderer = SahrRenderer::new(&options).expect("renderer");
    let first = renderer.render_frame(0).expect("frame");
    let second = renderer.render_frame(1).expect("frame");
    assert_eq!(first.setup.scene, second.setup.scene);
    assert_eq!(
        datasets::RenderSettings {
            seed: 0,
            ..first.setup.settings.clone()
        },
        datasets::RenderSettings {
            seed: 0,
            ..second.setup.settings.clone()
        },
        "everything but the sensor noise seed is the same"
    );
    assert_eq!(first.truth.record.poses, second.truth.record.poses);
    assert_eq!(first.truth.visibility, second.truth.visibility);
    assert_ne!(first.image.as_raw(), second.image.as_raw());
    let mean_abs: f64 = first
        .image
        .as_raw()
        .iter()
        .zip(second.image.as_raw())
        .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
        .sum::<f64>()
        / first.image.as_raw().len() as f64;
    assert!(
        mean_abs > 0.5 && mean_abs < 5.0,
        "mean |difference| {mean_abs}"
    );
}

#[test]
fn absent_targets_have_no_truth() {
    let frame = render_sahr_frame(
        &SahrOptions {
            absent_probability: 1.0,
            ..wide_options()
        },
        0,
    )
    .expect("frame");
    assert!(frame.truth.pose("robot_left").is_none());
    assert!(frame.truth.pose("watch").is_none());
    assert!(!frame.truth.visibility.contains_key("watch"));
    assert!(frame.truth.pose("robot_right").is_some());
    assert!(frame.truth.pose("front").is_some());
    let identity = frame.truth.pose("table").expect("reference");
    assert!(identity.translation.vector.norm() < 1e-15);
}

#[test]
fn truth_camera_pose_projects_targets_consistently() {
    // The camera frame is OpenCV's: the board, seen from the +y side, appears
    // upright (its top row, y = 0, above its bottom row) and not mirrored
    // (x to the right).
    let frame = render_sahr_frame(&clean_options(), 0).expect("frame");
    let renderer = SahrRenderer::new(&clean_options()).expect("renderer");
    let camera_from_table = frame.truth.pose("front").expect("camera").inverse();
    let project = |x: f64, y: f64| {
        renderer
            .camera()
            .project(&(camera_from_table * Point3::new(x, y, 0.0)))
            .expect("in front")
    };
    let origin = project(0.0, 0.0);
    let along_x = project(0.288, 0.0);
    let along_y = project(0.0, 0.192);
    assert!(along_x.x > origin.x + 100.0);
    assert!(along_y.y > origin.y + 50.0);
}

#[test]
fn write_scene_writes_a_loadable_rig_frames_and_truth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = SahrOptions {
        frames: 2,
        image_width: 640,
        image_height: 360,
        focal_px: (470.0, 490.0),
        distortion: true,
        occlude_one_marker: 0.5,
        absent_probability: 0.3,
        ..SahrOptions::default()
    };
    let summary = write_scene(dir.path(), &options).expect("writes");
    let rig = rig::Rig::load(&summary.rig_path).expect("the written rig is valid");
    let renderer = SahrRenderer::new(&options).expect("renderer");
    assert_eq!(rig.reference, "table");
    assert_eq!(rig.targets, renderer.targets());
    let camera = rig.camera("front").expect("camera front");
    assert_eq!(
        camera.intrinsics.camera_matrix,
        renderer.intrinsics().camera_matrix
    );
    assert_eq!(
        camera.intrinsics.distortion,
        renderer.intrinsics().distortion
    );
    assert_eq!(summary.frame_paths.len(), 2);
    assert!(summary.frame_paths[1].ends_with("frames/000001.png"));

    let text = std::fs::read_to_string(&summary.truth_path).expect("truth");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2);
    for (index, line) in lines.iter().enumerate() {
        let plain: FrameRecord = serde_json::from_str(line).expect("a contract frame record");
        assert_eq!(plain.frame, index as u64);
        let truth: TruthFrame = serde_json::from_str(line).expect("a truth frame");
        assert_eq!(truth.record, plain);
        assert!(truth.visibility.contains_key("table"));
        for pose in &plain.poses {
            assert_eq!(pose.parent, "table");
            assert_eq!(pose.covariance, vec![0.0; 36]);
            assert_eq!(pose.cameras, vec!["front".to_string()]);
        }
        let expected = renderer.render_frame(index as u64).expect("frame");
        // serde_json's default float parsing may differ in the last bit.
        assert_eq!(truth.visibility, expected.truth.visibility);
        assert_eq!(truth.record.poses.len(), expected.truth.record.poses.len());
        for (read, made) in truth.record.poses.iter().zip(&expected.truth.record.poses) {
            assert_eq!((&read.parent, &read.child), (&made.parent, &made.child));
            for (a, b) in read.translation.iter().zip(&made.translation) {
                assert!((a - b).abs() < 1e-12);
            }
            for (a, b) in read.rotation.iter().zip(&made.rotation) {
                assert!((a - b).abs() < 1e-12);
            }
        }
        let image = image::open(&summary.frame_paths[index])
            .expect("png")
            .to_luma8();
        assert_eq!(image.as_raw(), expected.image.as_raw());
    }
}

#[test]
fn invalid_options_are_rejected() {
    let error = SahrRenderer::new(&SahrOptions {
        occlude_one_marker: 1.5,
        ..SahrOptions::default()
    })
    .expect_err("not a probability");
    assert!(error.to_string().contains("occlude_one_marker"));
}

/// Render time of full 1920×1080 frames (run with `--ignored --nocapture`;
/// set `SAHR_EXAMPLE_PNG=/path.png` to save the first frame).
#[test]
#[ignore]
fn render_time_1080p() {
    use std::time::Instant;
    let options = SahrOptions {
        distortion: true,
        occlude_one_marker: 0.5,
        ..SahrOptions::default()
    };
    let start = Instant::now();
    let renderer = SahrRenderer::new(&options).expect("renderer");
    println!("ray map etc.: {:.3} s", start.elapsed().as_secs_f64());
    let dir = tempfile::tempdir().expect("tempdir");
    let start = Instant::now();
    write_scene(
        dir.path(),
        &SahrOptions {
            frames: 3,
            ..options.clone()
        },
    )
    .expect("writes");
    println!(
        "write_scene, 3 frames with PNG files: {:.3} s per frame",
        start.elapsed().as_secs_f64() / 3.0
    );
    for threads in [1, rayon::current_num_threads()] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            for frame in 0..3 {
                let start = Instant::now();
                let setup = renderer.frame_setup(frame).expect("setup");
                let (_, stats) = datasets::render_linear(
                    &setup.scene,
                    &datasets::RayMap::new(renderer.camera()).expect("rays"),
                    &setup.table_from_front,
                    &setup.settings,
                )
                .expect("render");
                let linear_and_map = start.elapsed().as_secs_f64();
                let total =
                    (stats.exact_pixels + stats.smooth_pixels + stats.supersampled_pixels) as f64;
                let start = Instant::now();
                let rendered = renderer.render_frame(frame).expect("frame");
                println!(
                    "{threads} thread(s), frame {frame}: {:.3} s full pipeline ({} objects; pixels {:.1} % exact, {:.1} % smooth rule, {:.1} % supersampled; linear pass incl. a new ray map {:.3} s)",
                    start.elapsed().as_secs_f64(),
                    rendered.setup.scene.objects.len(),
                    100.0 * stats.exact_pixels as f64 / total,
                    100.0 * stats.smooth_pixels as f64 / total,
                    100.0 * stats.supersampled_pixels as f64 / total,
                    linear_and_map,
                );
                if frame == 0 && threads > 1 {
                    if let Ok(path) = std::env::var("SAHR_EXAMPLE_PNG") {
                        rendered.image.save(&path).expect("saves");
                        println!("saved {path}; truth {}", serde_json::to_string(&rendered.truth).expect("json"));
                    }
                }
            }
        });
    }
}

/// The sub-pixel position where a straight step edge crosses a scan line,
/// from the area-average pixel values along it: with `f` the fraction of
/// the far side's level in each pixel, a step at `e` gives
/// `Σ f = last + 0.5 − e` exactly.
fn step_crossing(values: &[f64], first: i64) -> f64 {
    let n = values.len();
    let near = 0.5 * (values[0] + values[1]);
    let far = 0.5 * (values[n - 1] + values[n - 2]);
    let fraction: f64 = values.iter().map(|v| (v - near) / (far - near)).sum();
    (first + n as i64 - 1) as f64 + 0.5 - fraction
}

/// Per scan line crossing an outer edge of one of robot_right's markers (the
/// black border against the white card, middle 60 % of each edge), the
/// distance between the edge position measured from the linear image by
/// exact area sums and where the true edge — the projection of the 3-D
/// marker edge through the (distorted) camera model — crosses that scan
/// line. Returns the worst and the mean distance, pixels.
fn edge_errors(options: &SahrOptions) -> (f64, f64) {
    let renderer = SahrRenderer::new(options).expect("renderer");
    let mut setup = renderer.frame_setup(0).expect("setup");
    // Uniform light, so that the black and white levels beside an edge are
    // constant and the area sums below are exact.
    setup.settings.illumination = datasets::Illumination::uniform();
    let rays = datasets::RayMap::new(renderer.camera()).expect("rays");
    let (linear, _) = datasets::render_linear(
        &setup.scene,
        &rays,
        &setup.table_from_front,
        &setup.settings,
    )
    .expect("render");
    assert_eq!(renderer.truth(&setup).visibility["robot_right"], 4);
    let target = renderer
        .targets()
        .iter()
        .find(|t| t.name == "robot_right")
        .expect("target");
    let table_from_target = setup
        .targets
        .iter()
        .find(|(n, _)| n == "robot_right")
        .expect("present")
        .1;
    let camera_from_target = setup.table_from_front.inverse() * table_from_target;
    let camera = renderer.camera();
    let project = |p: Point3<f64>| camera.project(&(camera_from_target * p)).expect("in front");
    let (mut worst, mut sum, mut count): (f64, f64, usize) = (0.0, 0.0, 0);
    for marker in target.markers() {
        for k in 0..4 {
            let (a, b) = (
                marker.corners_in_target[k],
                marker.corners_in_target[(k + 1) % 4],
            );
            let (pa, pb) = (project(a), project(b));
            let horizontal_scan = (pb.y - pa.y).abs() > (pb.x - pa.x).abs();
            // The scan-line coordinate (y for row scans, x for column scans)
            // along the projected edge, and the other coordinate.
            let along = |p: Point2<f64>| {
                if horizontal_scan {
                    (p.y, p.x)
                } else {
                    (p.x, p.y)
                }
            };
            let (start, end) = (
                along(project(a + (b - a) * 0.2)).0,
                along(project(a + (b - a) * 0.8)).0,
            );
            let (low, high) = (start.min(end).ceil() as i64, start.max(end).floor() as i64);
            for line in low..=high {
                // Bisect for the edge parameter whose projection lies on this
                // scan line.
                let (mut l0, mut l1) = (0.1, 0.9);
                let sign = (along(project(a + (b - a) * l1)).0
                    - along(project(a + (b - a) * l0)).0)
                    .signum();
                for _ in 0..80 {
                    let mid = 0.5 * (l0 + l1);
                    if (along(project(a + (b - a) * mid)).0 - line as f64) * sign < 0.0 {
                        l0 = mid;
                    } else {
                        l1 = mid;
                    }
                }
                let expected = along(project(a + (b - a) * (0.5 * (l0 + l1)))).1;
                let first = expected.floor() as i64 - 6;
                let values: Vec<f64> = (first..first + 14)
                    .map(|other| {
                        let (u, v) = if horizontal_scan {
                            (other, line)
                        } else {
                            (line, other)
                        };
                        f64::from(linear.get(u as u32, v as u32))
                    })
                    .collect();
                let error = (step_crossing(&values, first) - expected).abs();
                worst = worst.max(error);
                sum += error;
                count += 1;
            }
        }
    }
    assert!(count > 500, "only {count} scan lines");
    (worst, sum / count as f64)
}

#[test]
fn marker_edges_are_exact_to_a_thousandth_of_a_pixel() {
    let (worst, mean) = edge_errors(&clean_options());
    println!("pinhole: edge error worst {worst:.1e} px, mean {mean:.1e} px");
    assert!(worst < 1e-3, "worst edge error {worst} px");
}

#[test]
fn distorted_marker_edges_are_exact_to_a_thousandth_of_a_pixel() {
    // A strong barrel distortion; robot_right in the image's outer part.
    let options = SahrOptions {
        distortion: true,
        seed: 11,
        ..clean_options()
    };
    let renderer = SahrRenderer::new(&options).expect("renderer");
    let k1 = renderer.intrinsics().distortion[0];
    let (worst, mean) = edge_errors(&options);
    println!(
        "distortion {:?}: edge error worst {worst:.1e} px, mean {mean:.1e} px",
        renderer.intrinsics().distortion
    );
    assert!(k1.abs() > 0.01, "k1 = {k1}");
    assert!(worst < 1e-3, "worst edge error {worst} px");
}
