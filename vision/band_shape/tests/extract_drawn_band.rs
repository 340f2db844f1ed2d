//! The band's centreline from an image of a red band drawn round four pegs,
//! seen from 0.6 m above the board, against the truth it was drawn from.
#![allow(clippy::unwrap_used)]

use band_shape::{
    extract_band, pegs_inside, pegs_touched, shape_error, taut_loop, BandOutcome, ClosedLoop,
};
use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Point3, Rotation3, Translation3, UnitQuaternion};
use opencv::core::{Mat, Point, Scalar, Vector, CV_8UC3};
use opencv::imgproc;

const HEIGHT_M: f64 = 0.010;
const WIDTH_M: f64 = 0.004;

fn band_spec(rig_pegs: &[(&str, f64, f64)]) -> rig::BandSpec {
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
        pegs: rig_pegs
            .iter()
            .map(|(name, x, y)| rig::Peg {
                name: name.to_string(),
                centre_in_board: Point2::new(*x, *y),
                radius_m: 0.005,
                height_m: 0.03,
            })
            .collect(),
        target: None,
        // The benchmark's band board: markers of 40 mm round a 0.40 m square.
        board_area: rig::BoardArea {
            min_in_board: Point2::new(-0.22, -0.22),
            max_in_board: Point2::new(0.22, 0.22),
        },
        length_range_m: (0.04, 1.76),
    }
}

/// Four pegs at the corners of a 0.16 m square, counter-clockwise.
const SQUARE_PEGS: [(&str, f64, f64); 4] = [
    ("A", 0.08, 0.08),
    ("B", -0.08, 0.08),
    ("C", -0.08, -0.08),
    ("D", 0.08, -0.08),
];

/// The spec's pegs as the circles a taut loop goes round.
fn circles(spec: &rig::BandSpec) -> Vec<(Point2<f64>, f64)> {
    spec.pegs
        .iter()
        .map(|p| (p.centre_in_board, p.radius_m))
        .collect()
}

/// A camera 0.6 m above the board, looking down, slightly turned.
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

fn draw(truth: &ClosedLoop, camera: &CameraModel, board_from_camera: &Pose) -> Mat {
    draw_stroke(truth, camera, board_from_camera, WIDTH_M)
}

/// `truth` drawn in the band's colour as a stroke `width_m` wide.
fn draw_stroke(
    truth: &ClosedLoop,
    camera: &CameraModel,
    board_from_camera: &Pose,
    width_m: f64,
) -> Mat {
    let mut image =
        Mat::new_rows_cols_with_default(960, 1280, CV_8UC3, Scalar::new(150.0, 160.0, 165.0, 0.0))
            .unwrap();
    let camera_from_board = board_from_camera.inverse();
    let scale = 16.0; // 4 bits of sub-pixel precision for OpenCV's drawing
    let points: Vector<Point> = truth
        .densified(0.5e-3)
        .points_in_board
        .iter()
        .map(|p| {
            let pixel = camera
                .project(&(camera_from_board * Point3::new(p.x, p.y, HEIGHT_M)))
                .unwrap();
            Point::new(
                (pixel.x * scale).round() as i32,
                (pixel.y * scale).round() as i32,
            )
        })
        .collect();
    let distance = (camera_from_board * Point3::new(0.0, 0.0, HEIGHT_M))
        .coords
        .norm();
    let thickness_px = (width_m * camera.fx / distance).round() as i32;
    let mut polylines: Vector<Vector<Point>> = Vector::new();
    polylines.push(points);
    imgproc::polylines(
        &mut image,
        &polylines,
        true,
        Scalar::new(30.0, 30.0, 200.0, 0.0),
        thickness_px,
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

#[test]
fn centreline_of_a_drawn_band_lies_within_a_quarter_millimetre_of_the_truth() {
    let pegs = [
        ("A", 0.08, 0.08),
        ("B", -0.08, 0.08),
        ("C", -0.08, -0.08),
        ("D", 0.08, -0.08),
        ("E", 0.0, 0.0),
    ];
    let spec = band_spec(&pegs);
    let order: Vec<(Point2<f64>, f64)> = spec.pegs[..4]
        .iter()
        .map(|p| (p.centre_in_board, p.radius_m))
        .collect();
    let truth = taut_loop(&order, WIDTH_M).unwrap();
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let image = draw(&truth, &camera, &pose);

    let BandOutcome::Tracked(estimate) = extract_band(&image, &camera, &pose, &spec, &[]).unwrap()
    else {
        panic!("band lost");
    };
    let nodes = &estimate.centreline;
    let spacing = nodes
        .segments()
        .map(|(a, b)| (b - a).norm())
        .fold(0.0, f64::max);
    assert!(spacing <= 5e-3, "node spacing {spacing}");
    assert!(nodes.signed_area_m2() > 0.0, "counter-clockwise");
    let errors: Vec<f64> = nodes
        .points_in_board
        .iter()
        .map(|p| truth.distance_to(p))
        .collect();
    let mean_mm = 1e3 * errors.iter().sum::<f64>() / errors.len() as f64;
    let error = shape_error(nodes, &truth).unwrap();
    eprintln!(
        "{} nodes, mean node error {mean_mm:.3} mm, {error:?}",
        nodes.len()
    );
    assert!(mean_mm < 0.25, "mean node error {mean_mm:.3} mm");
    assert!(error.hausdorff_mm < 1.5 && error.iou > 0.98, "{error:?}");
    let within: usize = errors
        .iter()
        .zip(&estimate.covariances)
        .filter(|(e, c)| **e <= 2.0 * c[(0, 0)].sqrt())
        .count();
    let share = within as f64 / errors.len() as f64;
    eprintln!("{:.0} % of nodes within 2σ", 100.0 * share);
    assert!(share >= 0.9, "{share}");

    let mut inside = pegs_inside(nodes, &spec.pegs);
    inside.sort();
    assert_eq!(inside, vec!["A", "B", "C", "D", "E"]);
    let touched = pegs_touched(nodes, &spec.pegs, WIDTH_M, 1e-3);
    assert_eq!(touched.len(), 4, "{touched:?}");
    assert!(!touched.contains(&"E".to_string()));
}

#[test]
fn a_band_cut_by_a_tool_is_reported_lost_not_guessed() {
    let spec = band_spec(&SQUARE_PEGS);
    let order = circles(&spec);
    let truth = taut_loop(&order, WIDTH_M).unwrap();
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let mut image = draw(&truth, &camera, &pose);
    // A tool across one side of the band.
    imgproc::rectangle(
        &mut image,
        opencv::core::Rect::new(0, 0, 1280, 470),
        Scalar::new(60.0, 60.0, 60.0, 0.0),
        -1,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    let outcome = extract_band(&image, &camera, &pose, &spec, &[]).unwrap();
    assert!(matches!(outcome, BandOutcome::Lost { .. }), "{outcome:?}");
}

#[test]
fn tracker_bridges_a_tool_over_the_band_and_recovers_after_losing_it() {
    let spec = band_spec(&SQUARE_PEGS);
    let order = circles(&spec);
    let truth = taut_loop(&order, WIDTH_M).unwrap();
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let clean = draw(&truth, &camera, &pose);
    let with_tool = |rect: opencv::core::Rect| {
        let mut image = clean.clone();
        imgproc::rectangle(
            &mut image,
            rect,
            Scalar::new(70.0, 70.0, 75.0, 0.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .unwrap();
        image
    };
    let mut tracker = band_shape::BandTracker::default();
    assert!(matches!(
        tracker.update(&clean, &camera, &pose, &spec, &[]).unwrap(),
        BandOutcome::Tracked(_)
    ));

    // A tweezer across one side: about a tenth of the band hidden.
    let occluded = with_tool(opencv::core::Rect::new(560, 0, 60, 960));
    let BandOutcome::Tracked(estimate) = tracker
        .update(&occluded, &camera, &pose, &spec, &[])
        .unwrap()
    else {
        panic!("a tenth hidden must still be tracked");
    };
    let nodes = &estimate.centreline;
    let error = shape_error(nodes, &truth).unwrap();
    let errors: Vec<f64> = nodes
        .points_in_board
        .iter()
        .map(|p| truth.distance_to(p))
        .collect();
    let within = errors
        .iter()
        .zip(&estimate.covariances)
        .filter(|(e, c)| **e <= 2.0 * c[(0, 0)].sqrt())
        .count() as f64
        / errors.len() as f64;
    let largest_sigma = estimate
        .covariances
        .iter()
        .map(|c| c[(0, 0)].sqrt())
        .fold(0.0, f64::max);
    let smallest_sigma = estimate
        .covariances
        .iter()
        .map(|c| c[(0, 0)].sqrt())
        .fold(f64::MAX, f64::min);
    eprintln!(
        "occluded: {error:?}, {:.0} % within 2σ, σ {:.3}–{:.3} mm",
        100.0 * within,
        1e3 * smallest_sigma,
        1e3 * largest_sigma
    );
    assert!(
        error.hausdorff_mm < 3.0 && error.mean_mm < 0.5 && error.iou > 0.98,
        "{error:?}"
    );
    assert!(within >= 0.9);
    assert!(
        largest_sigma > 3.0 * smallest_sigma,
        "hidden nodes are more uncertain"
    );

    // Most of the band hidden: lost, not guessed.
    let hidden = with_tool(opencv::core::Rect::new(0, 0, 1280, 500));
    assert!(matches!(
        tracker.update(&hidden, &camera, &pose, &spec, &[]).unwrap(),
        BandOutcome::Lost { .. }
    ));
    // Back in view: found again.
    let BandOutcome::Tracked(again) = tracker.update(&clean, &camera, &pose, &spec, &[]).unwrap()
    else {
        panic!("recovers when the band reappears");
    };
    assert!(shape_error(&again.centreline, &truth).unwrap().mean_mm < 0.3);
}

/// A band-coloured ring round the band's pegs but far wider than the band
/// (an O-ring, a tool's rubber pad) is not the band (issue 13).
#[test]
fn a_ring_much_wider_than_the_band_is_not_the_band() {
    let spec = band_spec(&SQUARE_PEGS);
    let order = circles(&spec);
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let loop_ = taut_loop(&order, WIDTH_M).unwrap();
    // The band itself is found; the same loop 2.5 times as wide is not
    // (the tracker, as the pipeline runs it: the ring, then its edges).
    let band = draw_stroke(&loop_, &camera, &pose, WIDTH_M);
    assert!(matches!(
        band_shape::BandTracker::default()
            .update(&band, &camera, &pose, &spec, &[])
            .unwrap(),
        BandOutcome::Tracked(_)
    ));
    let wide = draw_stroke(&loop_, &camera, &pose, 2.5 * WIDTH_M);
    match band_shape::BandTracker::default()
        .update(&wide, &camera, &pose, &spec, &[])
        .unwrap()
    {
        BandOutcome::Lost { reason } => {
            assert!(reason.contains("not the band's edges"), "{reason}")
        }
        BandOutcome::Tracked(_) => panic!("a 10 mm ring was taken for the 4 mm band"),
    }
}

/// A tool pulls the band outward between two pegs and hides the apex of
/// the pull (issue 13): the two straight runs entering the tool pin it, so
/// the hidden stretch is bridged to where they meet (or round the gripper
/// tip the kinematics give), not cut across as a chord.
#[test]
fn a_pulled_band_whose_apex_a_tool_hides_is_bridged_to_the_apex() {
    let spec = band_spec(&SQUARE_PEGS);
    let apex = Point2::new(0.17, 0.0);
    // The tool's finger is thin: the band turns round a 1.5 mm circle.
    let mut order = circles(&spec);
    order.push((apex, 1.5e-3));
    let truth = taut_loop(&order, WIDTH_M).unwrap();
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let clean = draw(&truth, &camera, &pose);
    // The tool seen from above: a grey disc 55 mm round the apex.
    let tool_radius_m = 0.055;
    let camera_from_board = pose.inverse();
    let project = |p: Point2<f64>| {
        camera
            .project(&(camera_from_board * Point3::new(p.x, p.y, HEIGHT_M)))
            .unwrap()
    };
    let centre_px = project(apex);
    let radius_px = (project(apex + nalgebra::Vector2::new(tool_radius_m, 0.0)) - centre_px).norm();
    let mut occluded = clean.clone();
    imgproc::circle(
        &mut occluded,
        Point::new(centre_px.x.round() as i32, centre_px.y.round() as i32),
        radius_px.round() as i32,
        Scalar::new(70.0, 70.0, 75.0, 0.0),
        -1,
        imgproc::LINE_8,
        0,
    )
    .unwrap();
    let hidden_share = truth
        .densified(0.5e-3)
        .points_in_board
        .iter()
        .filter(|p| (*p - apex).norm() < tool_radius_m)
        .count() as f64
        / truth.densified(0.5e-3).points_in_board.len() as f64;
    let tip = band_shape::HiddenDisc {
        centre_in_board: apex,
        radius_m: tool_radius_m,
        holds_band: true,
    };
    for (label, tips) in [("no gripper tips", vec![]), ("the gripper tip", vec![tip])] {
        let mut tracker = band_shape::BandTracker::default();
        assert!(matches!(
            tracker.update(&clean, &camera, &pose, &spec, &[]).unwrap(),
            BandOutcome::Tracked(_)
        ));
        let BandOutcome::Tracked(estimate) = tracker
            .update(&occluded, &camera, &pose, &spec, &tips)
            .unwrap()
        else {
            panic!("{label}: the pulled band is tracked with its apex hidden");
        };
        let error = shape_error(&estimate.centreline, &truth).unwrap();
        let within = estimate
            .centreline
            .points_in_board
            .iter()
            .zip(&estimate.covariances)
            .filter(|(p, c)| truth.distance_to(p) <= 2.0 * c[(0, 0)].sqrt())
            .count() as f64
            / estimate.covariances.len() as f64;
        eprintln!(
            "{label}: {:.0} % hidden, {error:?}, {:.0} % of the nodes within 2σ",
            100.0 * hidden_share,
            100.0 * within
        );
        assert!(hidden_share > 0.12 && hidden_share < 0.25);
        assert!(
            error.hausdorff_mm < 3.0 && error.mean_mm < 0.5 && error.iou > 0.98,
            "{label}: {error:?}"
        );
        assert!(within >= 0.9, "{label}: {within}");
    }
}

/// A tool's two fingers pull a stretch of the band 4 cm out between two
/// frames (issue 13): the stretch between the fingers is in plain view but
/// lies where following does not look, so following alone bridges it as
/// hidden, and the two runs into the fingers extended to where they meet
/// overshoot it by centimetres. The band-coloured stroke that loop leaves
/// unexplained sends the tracker to find the band afresh.
#[test]
fn a_stretch_pulled_beyond_the_followed_search_is_found_afresh() {
    let spec = band_spec(&SQUARE_PEGS);
    let pegs = circles(&spec);
    let square = taut_loop(&pegs, WIDTH_M).unwrap();
    // The fingers: not pegs of the rig, 1.5 mm round.
    let finger = |x: f64| (Point2::new(x, 0.125), 0.0015);
    let pulled = taut_loop(
        &[
            pegs[0],
            finger(0.03),
            finger(-0.03),
            pegs[1],
            pegs[2],
            pegs[3],
        ],
        WIDTH_M,
    )
    .unwrap();
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let mut tracker = band_shape::BandTracker::default();
    let first = tracker
        .update(&draw(&square, &camera, &pose), &camera, &pose, &spec, &[])
        .unwrap();
    assert!(matches!(first, BandOutcome::Tracked(_)));
    let BandOutcome::Tracked(estimate) = tracker
        .update(&draw(&pulled, &camera, &pose), &camera, &pose, &spec, &[])
        .unwrap()
    else {
        panic!("the pulled band is plainly visible: found afresh");
    };
    let error = shape_error(&estimate.centreline, &pulled).unwrap();
    eprintln!("pulled by two fingers: {error:?}");
    assert!(error.hausdorff_mm < 3.0, "{error:?}");
}

/// A band-coloured ring (another rubber band) lying across the band: the
/// band might run along either of its arcs, so no loop is reported as the
/// band; the reason says what the image holds.
#[test]
fn a_band_coloured_ring_across_the_band_is_not_guessed_through() {
    let spec = band_spec(&SQUARE_PEGS);
    let square = taut_loop(&circles(&spec), WIDTH_M).unwrap();
    let across = taut_loop(&[(Point2::new(0.0, 0.087), 0.012)], WIDTH_M).unwrap();
    let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
    let pose = board_from_camera();
    let mut image = draw(&square, &camera, &pose);
    let ring = draw(&across, &camera, &pose);
    let mut both = Mat::default();
    opencv::core::min(&image, &ring, &mut both).unwrap();
    image = both;
    let mut tracker = band_shape::BandTracker::default();
    // First as the first frame, then following the band found without it.
    for prior in [None, Some(draw(&square, &camera, &pose))] {
        if let Some(clean) = prior {
            let first = tracker.update(&clean, &camera, &pose, &spec, &[]).unwrap();
            assert!(matches!(first, BandOutcome::Tracked(_)));
        }
        match tracker.update(&image, &camera, &pose, &spec, &[]).unwrap() {
            BandOutcome::Lost { reason } => {
                assert!(reason.contains("outside it"), "{reason}")
            }
            BandOutcome::Tracked(estimate) => panic!(
                "reported tracked: {:?}",
                shape_error(&estimate.centreline, &square).unwrap()
            ),
        }
    }
}
