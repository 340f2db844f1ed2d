//! The rubber-band scene: markers where the truth projects them, red band
//! pixels where the truth centreline projects, determinism, occlusion by
//! tools, and the files written.

use std::collections::BTreeMap;
use std::time::Instant;

use datasets::presets::band::{BAND_COLOR_HSV, TOP_CAMERA};
use datasets::{write_band_scene, BandFrame, BandOptions, BandRenderer};
use image::RgbImage;
use nalgebra::{Point2, Point3};
use opencv::core::{Mat, Point2f, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;

fn to_mat(image: &RgbImage) -> Mat {
    let rows = image.height() as i32;
    let cols = image.width() as i32;
    let flat = Mat::new_rows_cols_with_data(rows, 3 * cols, image.as_raw())
        .expect("wraps the image")
        .try_clone()
        .expect("copies");
    flat.reshape(3, rows)
        .expect("3 channels")
        .try_clone()
        .expect("copies")
}

fn options(seed: u64) -> BandOptions {
    BandOptions {
        seed,
        camera_height_m: (0.6, 0.75),
        max_tilt_deg: 12.0,
        tool_probability: 0.0,
        ..BandOptions::default()
    }
}

fn render(renderer: &BandRenderer, frame: u64) -> BandFrame {
    let start = Instant::now();
    let rendered = renderer.render_frame(frame).expect("renders");
    eprintln!(
        "frame {frame}: {}×{} RGB in {:.2} s, visible fraction {:.3}, tools {}",
        rendered.image.width(),
        rendered.image.height(),
        start.elapsed().as_secs_f64(),
        rendered.truth.visible_fraction,
        rendered.setup.tools
    );
    rendered
}

/// The pixel of a board-frame point.
fn project(renderer: &BandRenderer, frame: &BandFrame, point: Point3<f64>) -> Option<Point2<f64>> {
    let top_from_board = frame.truth.board_from_camera.inverse();
    renderer.camera().project(&(top_from_board * point))
}

#[test]
fn board_markers_are_detected_where_the_truth_projects_them() {
    // Sharp and noiseless: OpenCV's corners within 0.35 px of the truth.
    // (OpenCV 4.6's sub-pixel refinement on these 50–60 px markers, 8–10 px
    // cells, is off by 0.13–0.31 px depending on the pose, pulling the quad
    // outwards; the rendered edges themselves lie within 0.01 px of the
    // truth, see `marker_edges_render_exactly_where_the_truth_projects_them`.)
    let sharp = BandOptions {
        psf_sigma_px: Some(0.0),
        sensor_noise: false,
        ..options(3)
    };
    check_markers(&BandRenderer::new(&sharp).expect("renderer"), 0.35);
    // Blurred and noisy (the default sensor): within 0.5 px.
    check_markers(&BandRenderer::new(&options(3)).expect("renderer"), 0.5);
}

const WINDOW: i32 = 4;

fn check_markers(renderer: &BandRenderer, tolerance_px: f64) {
    for frame in [0u64, 3] {
        let rendered = render(renderer, frame);
        let mut gray = Mat::default();
        imgproc::cvt_color(
            &to_mat(&rendered.image),
            &mut gray,
            imgproc::COLOR_RGB2GRAY,
            0,
        )
        .expect("gray");
        let dictionary = renderer.target().dictionary;
        let dict =
            opencv::aruco::get_predefined_dictionary_i32(dictionary.opencv_id).expect("dict");
        let mut parameters = opencv::aruco::DetectorParameters::create().expect("parameters");
        parameters.set_corner_refinement_method(opencv::aruco::CORNER_REFINE_SUBPIX);
        parameters.set_corner_refinement_win_size(WINDOW);
        parameters.set_min_marker_distance_rate(0.01);
        parameters.set_corner_refinement_min_accuracy(0.001);
        parameters.set_corner_refinement_max_iterations(100);
        let mut corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        let mut rejected: Vector<Vector<Point2f>> = Vector::new();
        opencv::aruco::detect_markers(
            &gray,
            &dict,
            &mut corners,
            &mut ids,
            &parameters,
            &mut rejected,
        )
        .expect("detects");
        let mut found: BTreeMap<i32, Vec<[f64; 2]>> = BTreeMap::new();
        // Of several detections of one id (OpenCV can report a marker's
        // outline and a contour a few pixels inside it), the largest.
        let perimeter = |quad: &[[f64; 2]]| -> f64 {
            (0..4)
                .map(|k| {
                    let (a, b) = (quad[k], quad[(k + 1) % 4]);
                    (a[0] - b[0]).hypot(a[1] - b[1])
                })
                .sum()
        };
        for (id, quad) in ids.iter().zip(corners.iter()) {
            let quad: Vec<[f64; 2]> = quad
                .iter()
                .map(|p| [f64::from(p.x), f64::from(p.y)])
                .collect();
            if found
                .get(&id)
                .is_none_or(|existing| perimeter(&quad) > perimeter(existing))
            {
                found.insert(id, quad);
            }
        }
        let mut expected_visible = 0;
        let mut worst: f64 = 0.0;
        for marker in renderer.target().markers() {
            let truth: Vec<Point2<f64>> = marker
                .corners_in_target
                .iter()
                .map(|corner| project(renderer, &rendered, *corner).expect("in front"))
                .collect();
            if !truth
                .iter()
                .all(|pixel| renderer.camera().contains(pixel, 10.0))
            {
                continue;
            }
            expected_visible += 1;
            let detected = found
                .get(&(marker.id as i32))
                .unwrap_or_else(|| panic!("frame {frame}: marker {} not detected", marker.id));
            for (seen, truth) in detected.iter().zip(&truth) {
                worst = worst.max((seen[0] - truth.x).hypot(seen[1] - truth.y));
            }
        }
        eprintln!("frame {frame}: {expected_visible} markers, worst corner error {worst:.3} px");
        assert!(expected_visible >= 3, "frame {frame}: {expected_visible}");
        assert!(
            worst < tolerance_px,
            "frame {frame}: worst corner error {worst} px"
        );
        // No stray ids.
        assert!(found.keys().all(|id| (0..4).contains(id)), "{found:?}");
    }
}

/// The red mask by the rig's HSV ranges.
fn red_mask(image: &RgbImage) -> Mat {
    let mut hsv = Mat::default();
    imgproc::cvt_color(&to_mat(image), &mut hsv, imgproc::COLOR_RGB2HSV, 0).expect("hsv");
    let mut mask = Mat::default();
    for (k, [low, high]) in BAND_COLOR_HSV.iter().enumerate() {
        let scalar =
            |c: &[u8; 3]| Scalar::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2]), 0.0);
        let mut part = Mat::default();
        opencv::core::in_range(&hsv, &scalar(low), &scalar(high), &mut part).expect("in range");
        if k == 0 {
            mask = part;
        } else {
            let mut both = Mat::default();
            opencv::core::bitwise_or(&mask, &part, &mut both, &opencv::core::no_array())
                .expect("or");
            mask = both;
        }
    }
    mask
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let length2 = dx * dx + dy * dy;
    let t = if length2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

fn check_band_pixels(renderer: &BandRenderer, rendered: &BandFrame) {
    let mask = red_mask(&rendered.image);
    let options = renderer.options();
    let height = options.band_height_m;
    let half_width = options.band_width_m / 2.0;
    let truth = &rendered.truth;
    // The projected centreline and the band's half width in pixels.
    let mut projected = Vec::new();
    let mut half_width_px: f64 = 0.0;
    let n = truth.centreline.len();
    for i in 0..n {
        let (p, q) = (truth.centreline[i], truth.centreline[(i + 1) % n]);
        let pixel = project(renderer, rendered, Point3::new(p[0], p[1], height)).expect("front");
        let (tx, ty) = (q[0] - p[0], q[1] - p[1]);
        let norm = tx.hypot(ty).max(1e-12);
        let side = Point3::new(
            p[0] - ty / norm * half_width,
            p[1] + tx / norm * half_width,
            height,
        );
        let edge = project(renderer, rendered, side).expect("front");
        half_width_px = half_width_px.max((edge - pixel).norm());
        projected.push([pixel.x, pixel.y]);
    }
    // ≥ 95 % of the visible centreline points land on red pixels.
    let (mut visible, mut on_red) = (0usize, 0usize);
    for (pixel, &seen) in projected.iter().zip(&truth.visible) {
        if !seen {
            continue;
        }
        visible += 1;
        let (u, v) = (pixel[0].round() as i32, pixel[1].round() as i32);
        if *mask.at_2d::<u8>(v, u).expect("pixel") > 0 {
            on_red += 1;
        }
    }
    let fraction = on_red as f64 / visible.max(1) as f64;
    // Every red pixel lies within half the width + 1.5 px of the centreline.
    let (mut red, mut far, mut worst) = (0usize, 0usize, 0.0f64);
    for v in 0..mask.rows() {
        for u in 0..mask.cols() {
            if *mask.at_2d::<u8>(v, u).expect("pixel") == 0 {
                continue;
            }
            red += 1;
            let p = [f64::from(u), f64::from(v)];
            let distance = (0..projected.len())
                .map(|i| segment_distance(p, projected[i], projected[(i + 1) % projected.len()]))
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(distance);
            if distance > half_width_px + 1.5 {
                far += 1;
            }
        }
    }
    eprintln!(
        "frame {}: {on_red}/{visible} visible centreline points on red ({:.1} %), {red} red \
         pixels, worst distance {worst:.2} px (half width {half_width_px:.2} px), {far} too far",
        truth.frame,
        100.0 * fraction
    );
    assert!(visible > 300, "{visible}");
    assert!(fraction >= 0.95, "{fraction}");
    assert!(red > 1000, "{red}");
    assert_eq!(far, 0, "red pixels away from the band");
}

#[test]
fn red_band_pixels_lie_on_the_true_centreline() {
    let renderer = BandRenderer::new(&options(5)).expect("renderer");
    for frame in [0u64, 2, 5] {
        let rendered = render(&renderer, frame);
        check_band_pixels(&renderer, &rendered);
    }
}

#[test]
fn tools_hide_the_band_and_the_band_pixels_stay_exact() {
    let with_tools = BandOptions {
        tool_probability: 1.0,
        ..options(11)
    };
    let without_tools = options(11);
    let tooled = BandRenderer::new(&with_tools).expect("renderer");
    let clean = BandRenderer::new(&without_tools).expect("renderer");
    let frame = 1;
    let a = render(&tooled, frame);
    let b = render(&clean, frame);
    assert!(a.setup.tools >= 1);
    assert_eq!(b.setup.tools, 0);
    assert!(
        a.truth.visible_fraction < b.truth.visible_fraction - 0.005,
        "{} vs {}",
        a.truth.visible_fraction,
        b.truth.visible_fraction
    );
    // The same centreline either way; the hidden points are those under the
    // tool.
    assert_eq!(a.truth.centreline, b.truth.centreline);
    check_band_pixels(&tooled, &a);
    // Pegs hide a little of the band seen off-centre, never most of it.
    assert!(
        b.truth.visible_fraction > 0.8,
        "{}",
        b.truth.visible_fraction
    );
}

#[test]
fn band_frames_are_deterministic_and_seeded() {
    let options = BandOptions {
        tool_probability: 0.5,
        ..options(21)
    };
    let first = BandRenderer::new(&options).expect("renderer");
    let second = BandRenderer::new(&options).expect("renderer");
    let a = render(&first, 4);
    let b = render(&second, 4);
    assert_eq!(a.image.as_raw(), b.image.as_raw());
    assert_eq!(a.truth, b.truth);
    let other = BandRenderer::new(&BandOptions {
        seed: 22,
        ..options
    })
    .expect("renderer")
    .render_frame(4)
    .expect("renders");
    assert_ne!(a.image.as_raw(), other.image.as_raw());
}

#[test]
fn truth_describes_the_loop() {
    let renderer = BandRenderer::new(&options(1)).expect("renderer");
    let setup = renderer.frame_setup(0).expect("setup");
    let truth = renderer.truth(&setup);
    let points = &truth.centreline;
    // Counter-clockwise seen from the camera (+z towards it), spacing ≤ 1 mm.
    let n = points.len();
    let area: f64 = (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    assert!(area > 0.0);
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        assert!((a[0] - b[0]).hypot(a[1] - b[1]) <= 0.001 + 1e-12);
    }
    assert_eq!(truth.target, vec!["C", "M", "J", "F"]);
    assert_eq!(truth.pegs_touched, truth.target);
    // C, M, J, F and the grid pegs E, H, I, D lie inside.
    let mut inside = truth.pegs_inside.clone();
    inside.sort();
    assert_eq!(inside, vec!["C", "D", "E", "F", "H", "I", "J", "M"]);
    // In every default shape, every point is at radius + width/2 from the
    // target pegs or farther, and no other peg comes within 3 mm of the
    // band's edge (so the band touches exactly the target pegs).
    let pegs = &renderer.options().pegs;
    for frame in (0..8).step_by(2) {
        let truth = renderer.truth(&renderer.frame_setup(frame).expect("setup"));
        assert_eq!(truth.pegs_touched.len(), truth.target.len());
        for p in &truth.centreline {
            for peg in pegs {
                let d = (p[0] - peg.center[0]).hypot(p[1] - peg.center[1]);
                if truth.target.contains(&peg.name) {
                    assert!(d >= 0.007 - 1e-9);
                } else {
                    assert!(d >= 0.007 + 0.003, "frame {frame}: peg {} at {d}", peg.name);
                }
            }
        }
    }
}

#[test]
fn writes_rig_intrinsics_frames_and_truth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = BandOptions {
        frames: 2,
        image_width: 320,
        image_height: 240,
        focal_px: (250.0, 250.0),
        ..options(2)
    };
    let summary = write_band_scene(dir.path(), &options).expect("writes");
    assert_eq!(summary.frame_paths.len(), 2);
    let image = image::open(&summary.frame_paths[0]).expect("png");
    assert_eq!(image.color(), image::ColorType::Rgb8);
    assert_eq!((image.width(), image.height()), (320, 240));
    let rig = std::fs::read_to_string(&summary.rig_path).expect("rig");
    for line in [
        "reference = \"band_board\"",
        "name = \"top\"",
        "intrinsics = \"top.yaml\"",
        "kind = \"marker_square\"",
        "dictionary = \"DICT_4X4_50\"",
        "ids = [0, 1, 2, 3]",
        "marker_length = 0.04",
        "side = 0.4",
        "[band]",
        "board = \"band_board\"",
        "camera = \"top\"",
        "height = 0.01",
        "width = 0.004",
        "color_hsv = [[[0, 120, 70], [10, 255, 255]], [[170, 120, 70], [180, 255, 255]]]",
        "  { name = \"A\", center = [0.08, 0.08], radius = 0.005, height = 0.03 },",
        "  { name = \"B\", center = [-0.08, 0.08], radius = 0.005, height = 0.03 },",
        "target = [\"C\", \"M\", \"J\", \"F\"]",
    ] {
        assert!(rig.lines().any(|l| l == line), "missing {line:?} in\n{rig}");
    }
    assert!(summary
        .intrinsics_path
        .ends_with(format!("{TOP_CAMERA}.yaml")));
    let intrinsics = rig::Intrinsics::load(&summary.intrinsics_path).expect("intrinsics");
    assert_eq!(intrinsics.image_width, 320);
    let truth = std::fs::read_to_string(&summary.truth_path).expect("truth");
    let lines: Vec<serde_json::Value> = truth
        .lines()
        .map(|line| serde_json::from_str(line).expect("json"))
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[1]["frame"], 1);
    assert_eq!(lines[0]["poses"][0]["parent"], "band_board");
    assert_eq!(lines[0]["poses"][0]["child"], "top");
    assert_eq!(lines[0]["band"]["status"], "tracked");
    assert!(lines[0]["band"]["points"].as_array().expect("points").len() > 500);
    assert!(lines[0]["visible_fraction"].as_f64().expect("fraction") > 0.5);
}

/// Detector-free geometry check: looking straight down, the left edge of
/// marker 0's black top border row, located from exact pixel coverages
/// (row sums of the noiseless, unblurred linear image), lies where the
/// truth pose projects it.
#[test]
fn marker_edges_render_exactly_where_the_truth_projects_them() {
    use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
    let options = BandOptions {
        psf_sigma_px: Some(0.0),
        sensor_noise: false,
        ..options(4)
    };
    let renderer = BandRenderer::new(&options).expect("renderer");
    let mut setup = renderer.frame_setup(0).expect("setup");
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
        Vector3::x(),
        -Vector3::y(),
        -Vector3::z(),
    ]));
    let (cx_m, cy_m, height) = (0.1537, 0.1421, 0.7);
    setup.board_from_top = geometry::Pose::from_parts(
        Translation3::new(cx_m, cy_m, height),
        UnitQuaternion::from_rotation_matrix(&rotation),
    );
    let rays = datasets::RayMap::new(renderer.camera()).expect("rays");
    let [red, _, _] =
        datasets::render_linear_rgb(&setup.scene, &rays, &setup.board_from_top, &setup.settings)
            .expect("renders");
    let k = renderer.intrinsics().camera_matrix;
    let (f, cx, cy) = (k[(0, 0)], k[(0, 2)], k[(1, 2)]);
    // Marker 0 is centred on (0.2, 0.2): its top border row of cells spans
    // board y ∈ [0.22 − 0.04/6, 0.22]; image v grows with −y.
    let cell = 0.04 / 6.0;
    let mut worst: f64 = 0.0;
    for y in [0.22 - 0.3 * cell, 0.22 - 0.5 * cell, 0.22 - 0.7 * cell] {
        let v = (cy + f * (cy_m - y) / height).round() as u32;
        let edge = cx + f * (0.18 - cx_m) / height;
        let (u0, u1) = ((edge - 6.0).round() as u32, (edge + 4.0).round() as u32);
        let white = f64::from(red.get(u0, v));
        let black = f64::from(red.get(u1, v));
        let sum: f64 = (u0..=u1)
            .map(|u| (white - f64::from(red.get(u, v))) / (white - black))
            .sum();
        let found = f64::from(u1) + 0.5 - sum;
        eprintln!("row {v}: edge at {found:.4}, truth {edge:.4}");
        worst = worst.max((found - edge).abs());
    }
    assert!(worst < 0.01, "edge {worst} px off the truth");
}
