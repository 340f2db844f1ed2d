//! Per-frame cost of the band on a 1280×960 top-camera image (one core):
//! finding the ring from scratch, and following it from the last frame.
//! Issue 3's budget is 10 ms per frame.

use band_shape::{extract_band, taut_loop, BandTracker};
use criterion::{criterion_group, criterion_main, Criterion};
use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Point3, Rotation3, Translation3, UnitQuaternion};
use opencv::core::{Mat, Point, Scalar, Vector, CV_8UC3};
use opencv::imgproc;

const HEIGHT_M: f64 = 0.010;
const WIDTH_M: f64 = 0.004;

fn spec() -> rig::BandSpec {
    let peg = |name: &str, x: f64, y: f64| rig::Peg {
        name: name.into(),
        centre_in_board: Point2::new(x, y),
        radius_m: 0.005,
        height_m: 0.03,
    };
    rig::BandSpec {
        board: 0,
        camera: 0,
        height_m: HEIGHT_M,
        width_m: WIDTH_M,
        colour: vec![
            rig::HsvRange {
                low: [0.0, 120.0, 70.0],
                high: [10.0, 255.0, 255.0],
            },
            rig::HsvRange {
                low: [170.0, 120.0, 70.0],
                high: [180.0, 255.0, 255.0],
            },
        ],
        pegs: vec![
            peg("A", 0.08, 0.08),
            peg("B", -0.08, 0.08),
            peg("C", -0.08, -0.08),
            peg("D", 0.0, 0.0),
            peg("E", 0.08, -0.08),
        ],
        target: None,
        // The benchmark's band board: markers of 40 mm round a 0.40 m square.
        board_area: rig::BoardArea {
            min_in_board: Point2::new(-0.22, -0.22),
            max_in_board: Point2::new(0.22, 0.22),
        },
        length_range_m: (0.04, 1.76),
    }
}

fn scene() -> (Mat, CameraModel, Pose) {
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[-0.05, 0.01, 0.0, 0.0, 0.0]);
    let looking_down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
    ));
    let board_from_camera = Pose::from_parts(
        Translation3::new(0.01, -0.02, 0.6),
        UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.3)
            * UnitQuaternion::from_rotation_matrix(&looking_down),
    );
    let band = spec();
    let order: Vec<(Point2<f64>, f64)> = [0usize, 1, 2, 3, 4]
        .iter()
        .map(|&i| (band.pegs[i].centre_in_board, band.pegs[i].radius_m))
        .collect();
    let truth = taut_loop(&order, WIDTH_M).expect("loop");
    let camera_from_board = board_from_camera.inverse();
    let mut image =
        Mat::new_rows_cols_with_default(960, 1280, CV_8UC3, Scalar::new(150.0, 160.0, 165.0, 0.0))
            .expect("image");
    let points: Vector<Point> = truth
        .densified(0.5e-3)
        .points_in_board
        .iter()
        .filter_map(|p| camera.project(&(camera_from_board * Point3::new(p.x, p.y, HEIGHT_M))))
        .map(|pixel| {
            Point::new(
                (pixel.x * 16.0).round() as i32,
                (pixel.y * 16.0).round() as i32,
            )
        })
        .collect();
    let mut lines: Vector<Vector<Point>> = Vector::new();
    lines.push(points);
    imgproc::polylines(
        &mut image,
        &lines,
        true,
        Scalar::new(30.0, 30.0, 200.0, 0.0),
        7,
        imgproc::LINE_AA,
        4,
    )
    .expect("draw");
    (image, camera, board_from_camera)
}

fn band(c: &mut Criterion) {
    opencv::core::set_num_threads(1).expect("one thread");
    let (image, camera, board_from_camera) = scene();
    let spec = spec();
    let mut group = c.benchmark_group("band");
    group.bench_function("find_ring_1280x960", |b| {
        b.iter(|| extract_band(&image, &camera, &board_from_camera, &spec, &[]).expect("band"))
    });
    // What a tracker does on its first frame or after a loss: the ring,
    // then its edges followed until they settle (and the colour model).
    group.bench_function("find_in_tracker_1280x960", |b| {
        b.iter(|| {
            BandTracker::default()
                .update(&image, &camera, &board_from_camera, &spec, &[])
                .expect("band")
        })
    });
    let mut tracker = BandTracker::default();
    tracker
        .update(&image, &camera, &board_from_camera, &spec, &[])
        .expect("first frame");
    group.bench_function("follow_1280x960", |b| {
        b.iter(|| {
            tracker
                .update(&image, &camera, &board_from_camera, &spec, &[])
                .expect("band")
        })
    });
    group.finish();
}

criterion_group!(benches, band);
criterion_main!(benches);
