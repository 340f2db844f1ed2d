//! The band member of a tracked frame: a top camera sees the band board's
//! markers and a red band round its pegs.
#![allow(clippy::unwrap_used)]

use charuco::DetectorParams;
use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Point3, Rotation3, Translation3, UnitQuaternion};
use opencv::core::{Mat, Point, Point2f, Scalar, Vector, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use tracking::RigTracker;

const RIG: &str = r#"reference = "band_board"

[[camera]]
name = "top"
intrinsics = "top.yaml"

[[target]]
name = "band_board"
kind = "marker_square"
dictionary = "DICT_4X4_50"
ids = [0, 1, 2, 3]
marker_length = 0.040
side = 0.40

[band]
board = "band_board"
camera = "top"
height = 0.010
width = 0.004
color_hsv = [[[0, 120, 70], [10, 255, 255]], [[170, 120, 70], [180, 255, 255]]]
pegs = [
  { name = "A", center = [0.08, 0.08], radius = 0.005, height = 0.030 },
  { name = "B", center = [-0.08, 0.08], radius = 0.005, height = 0.030 },
  { name = "C", center = [-0.08, -0.08], radius = 0.005, height = 0.030 },
  { name = "D", center = [0.08, -0.08], radius = 0.005, height = 0.030 },
]
target = ["A", "B", "C", "D"]
"#;

const INTRINSICS: &str = "image_width: 1280\nimage_height: 960\ncamera_matrix: {rows: 3, cols: 3, data: [1000, 0, 639.5, 0, 1000, 479.5, 0, 0, 1]}\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n";

fn board_from_camera() -> Pose {
    let looking_down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    Pose::from_parts(
        Translation3::new(0.01, -0.02, 0.6),
        UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.3)
            * UnitQuaternion::from_rotation_matrix(&looking_down),
    )
}

/// The board's markers pasted in by homography, then the band drawn.
fn draw_scene(rig: &rig::Rig, camera: &CameraModel, band_pegs: &[usize]) -> Mat {
    let camera_from_board = board_from_camera().inverse();
    let project = |x: f64, y: f64, z: f64| {
        camera
            .project(&(camera_from_board * Point3::new(x, y, z)))
            .unwrap()
    };
    let mut image =
        Mat::new_rows_cols_with_default(960, 1280, CV_8UC3, Scalar::new(150.0, 160.0, 165.0, 0.0))
            .unwrap();
    let target = &rig.targets[0];
    let dictionary = charuco::opencv_dictionary(target.dictionary).unwrap();
    for marker in target.markers() {
        // Marker image with a one-cell white margin: 8 cells of 20 px.
        let mut cells = Mat::default();
        opencv::aruco::draw_marker(&dictionary, marker.id as i32, 120, &mut cells, 1).unwrap();
        let mut framed = Mat::default();
        opencv::core::copy_make_border(
            &cells,
            &mut framed,
            20,
            20,
            20,
            20,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(255.0),
        )
        .unwrap();
        let mut framed_bgr = Mat::default();
        imgproc::cvt_color(&framed, &mut framed_bgr, imgproc::COLOR_GRAY2BGR, 0).unwrap();
        let source: Vector<Point2f> = [(20.0, 20.0), (140.0, 20.0), (140.0, 140.0), (20.0, 140.0)]
            .iter()
            .map(|&(x, y)| Point2f::new(x, y))
            .collect();
        let destination: Vector<Point2f> = marker
            .corners_in_target
            .iter()
            .map(|c| {
                let p = project(c.x, c.y, c.z);
                Point2f::new(p.x as f32, p.y as f32)
            })
            .collect();
        let homography =
            imgproc::get_perspective_transform(&source, &destination, opencv::core::DECOMP_LU)
                .unwrap();
        let mut warped = Mat::default();
        imgproc::warp_perspective(
            &framed_bgr,
            &mut warped,
            &homography,
            image.size().unwrap(),
            imgproc::INTER_LINEAR,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .unwrap();
        let mut mask = Mat::default();
        let white =
            Mat::new_rows_cols_with_default(160, 160, opencv::core::CV_8UC1, Scalar::all(255.0))
                .unwrap();
        imgproc::warp_perspective(
            &white,
            &mut mask,
            &homography,
            image.size().unwrap(),
            imgproc::INTER_NEAREST,
            opencv::core::BORDER_CONSTANT,
            Scalar::all(0.0),
        )
        .unwrap();
        warped.copy_to_masked(&mut image, &mask).unwrap();
    }
    let band = rig.band.as_ref().unwrap();
    let circles: Vec<(Point2<f64>, f64)> = band_pegs
        .iter()
        .map(|&i| (band.pegs[i].centre_in_board, band.pegs[i].radius_m))
        .collect();
    let truth = band_shape::taut_loop(&circles, band.width_m).unwrap();
    let points: Vector<Point> = truth
        .densified(0.5e-3)
        .points_in_board
        .iter()
        .map(|p| {
            let pixel = project(p.x, p.y, band.height_m);
            Point::new(
                (pixel.x * 16.0).round() as i32,
                (pixel.y * 16.0).round() as i32,
            )
        })
        .collect();
    let mut lines: Vector<Vector<Point>> = Vector::new();
    lines.push(points);
    let thickness = (band.width_m * camera.fx / 0.59).round() as i32;
    imgproc::polylines(
        &mut image,
        &lines,
        true,
        Scalar::new(30.0, 30.0, 200.0, 0.0),
        thickness,
        imgproc::LINE_AA,
        4,
    )
    .unwrap();
    let mut blurred = Mat::default();
    imgproc::gaussian_blur(
        &image,
        &mut blurred,
        opencv::core::Size::new(3, 3),
        0.8,
        0.0,
        opencv::core::BORDER_DEFAULT,
    )
    .unwrap();
    blurred
}

fn tracked_band(band_pegs: &[usize]) -> (rig::BandRecord, band_shape::ClosedLoop) {
    let (band, truth, _) = tracked_band_and_annotation(band_pegs);
    (band, truth)
}

/// Also returns how many pixels the band annotation changed.
fn tracked_band_and_annotation(
    band_pegs: &[usize],
) -> (rig::BandRecord, band_shape::ClosedLoop, i32) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("top.yaml"), INTRINSICS).unwrap();
    std::fs::write(dir.path().join("rig.toml"), RIG).unwrap();
    let rig = rig::Rig::load(&dir.path().join("rig.toml")).unwrap();
    let camera = rig.cameras[0].intrinsics.camera_model();
    let image = draw_scene(&rig, &camera, band_pegs);
    let band = rig.band.clone().unwrap();
    let circles: Vec<(Point2<f64>, f64)> = band_pegs
        .iter()
        .map(|&i| (band.pegs[i].centre_in_board, band.pegs[i].radius_m))
        .collect();
    let truth = band_shape::taut_loop(&circles, band.width_m).unwrap();
    let mut tracker = RigTracker::new(rig, DetectorParams::default()).unwrap();
    let tracked = tracker.track(0, 0.0, &[("top".to_string(), &image)]);
    for warning in &tracked.warnings {
        eprintln!("{warning}");
    }
    let band_record = tracked.record.band.clone().expect("band member");
    let view = &tracked.views[0];
    let detector = tracker.detector("top").unwrap();
    let plain =
        tracking::annotate_image(&image, tracker.rig(), detector.camera(), &view.detections)
            .unwrap();
    let mut with_band = plain.clone();
    tracking::annotate_band(
        &mut with_band,
        tracker.rig(),
        detector.camera(),
        &view.detections,
        &band_record,
    )
    .unwrap();
    let mut difference = Mat::default();
    opencv::core::absdiff(&plain, &with_band, &mut difference).unwrap();
    let mut gray = Mat::default();
    imgproc::cvt_color(&difference, &mut gray, imgproc::COLOR_BGR2GRAY, 0).unwrap();
    let changed = opencv::core::count_non_zero(&gray).unwrap();
    (band_record, truth, changed)
}

#[test]
fn tracked_frame_carries_the_band_its_pegs_and_the_reached_target() {
    let (band, truth) = tracked_band(&[0, 1, 2, 3]);
    assert_eq!(band.status, "tracked");
    assert_eq!(
        (band.board.as_str(), band.camera.as_str()),
        ("band_board", "top")
    );
    assert_eq!(band.points.len(), band.covariance.len());
    let errors: Vec<f64> = band
        .points
        .iter()
        .map(|p| truth.distance_to(&Point2::new(p[0], p[1])))
        .collect();
    let mean_mm = 1e3 * errors.iter().sum::<f64>() / errors.len() as f64;
    eprintln!(
        "mean {mean_mm:.3} mm, {:?}, touched {:?}",
        band.shape_error, band.pegs_touched
    );
    assert!(
        mean_mm < 0.5,
        "mean {mean_mm:.3} mm (includes the board pose)"
    );
    assert_eq!(band.pegs_touched.len(), 4);
    assert_eq!(band.target_reached, Some(true));
    let error = band.shape_error.unwrap();
    assert!(error.iou > 0.98 && error.hausdorff_mm < 3.0, "{error:?}");
    let (_, _, changed) = tracked_band_and_annotation(&[0, 1, 2, 3]);
    assert!(
        changed > 1000,
        "the band annotation draws ({changed} pixels)"
    );
    let json = serde_json::to_string(&band).unwrap();
    assert!(json.contains("\"status\":\"tracked\"") && json.contains("\"target_reached\":true"));
}

#[test]
fn a_band_round_the_wrong_pegs_has_not_reached_the_target() {
    let (band, _) = tracked_band(&[0, 1, 2]);
    assert_eq!(band.status, "tracked");
    assert_eq!(band.pegs_touched.len(), 3, "{:?}", band.pegs_touched);
    assert_eq!(band.target_reached, Some(false));
    let mut inside = band.pegs_inside.clone();
    inside.sort();
    assert_eq!(inside, vec!["A", "B", "C"]);
}
