//! The `calibration` preset: true intrinsics on disk, the board inside the
//! image, and placements spread over the whole image.

use datasets::presets::calibration::{
    write_calibration_scene, CalibrationOptions, CalibrationRenderer, CALIBRATION_CAMERA,
};
use nalgebra::Point3;
use rig::CharucoLayout;

#[test]
fn renders_small_frames_with_true_intrinsics() {
    let dir = tempfile::tempdir().expect("temp dir");
    let options = CalibrationOptions {
        frames: 2,
        seed: 3,
        distortion: true,
        image_width: 480,
        image_height: 270,
        focal_px: (330.0, 370.0),
        board: datasets::presets::calibration::calibration_board(CharucoLayout::OpenCv),
        ..CalibrationOptions::default()
    };
    let summary = write_calibration_scene(dir.path(), &options).expect("render");
    assert_eq!(summary.frame_paths.len(), 2);
    for path in &summary.frame_paths {
        let image = image::open(path).expect("png").to_luma8();
        assert_eq!(image.dimensions(), (480, 270));
    }
    assert_eq!(
        summary.intrinsics_path,
        dir.path().join(format!("{CALIBRATION_CAMERA}.yaml"))
    );
    let loaded = rig::Intrinsics::load(&summary.intrinsics_path).expect("cam.yaml parses");
    let renderer = CalibrationRenderer::new(&options).expect("renderer");
    let truth = renderer.intrinsics();
    assert_eq!((loaded.image_width, loaded.image_height), (480, 270));
    assert!((loaded.camera_matrix - truth.camera_matrix).abs().max() < 1e-6);
    assert!(loaded.distortion.iter().any(|&k| k != 0.0));
    let rig = rig::Rig::load(&summary.rig_path).expect("rig.toml loads");
    assert!(format!("{rig:?}").contains("board"));
    let lines = std::fs::read_to_string(&summary.truth_path).expect("truth");
    assert_eq!(lines.lines().count(), 2);
}

#[test]
fn placements_keep_the_board_inside_and_cover_the_image() {
    let options = CalibrationOptions {
        distortion: true,
        seed: 5,
        ..CalibrationOptions::default()
    };
    let renderer = CalibrationRenderer::new(&options).expect("renderer");
    let model = renderer.camera();
    let (width, height) = (1920.0, 1080.0);
    let board = &options.board;
    let centre = Point3::new(
        f64::from(board.squares_x) * board.square_length_m / 2.0,
        f64::from(board.squares_y) * board.square_length_m / 2.0,
        0.0,
    );
    let mut all_inside = 0;
    let mut centres = Vec::new();
    for frame in 0..30 {
        let placement = renderer.placement(frame).expect("placement");
        let camera_from_board = placement.board_from_camera.inverse();
        let inside = renderer.corners().iter().all(|corner| {
            model
                .project(&(camera_from_board * corner))
                .is_some_and(|pixel| model.contains(&pixel, 0.0))
        });
        if inside {
            all_inside += 1;
        }
        let pixel = model
            .project(&(camera_from_board * centre))
            .expect("centre projects");
        centres.push(pixel);
    }
    assert!(all_inside >= 27, "{all_inside} of 30 frames");
    for (left, top) in [(true, true), (true, false), (false, true), (false, false)] {
        assert!(
            centres
                .iter()
                .any(|p| (p.x < width / 2.0) == left && (p.y < height / 2.0) == top),
            "quadrant left={left} top={top} not reached"
        );
    }
    let near = |value: f64, edge: f64, size: f64| (value - edge).abs() < 0.15 * size;
    assert!(centres.iter().any(|p| near(p.x, 0.0, width)), "left edge");
    assert!(
        centres.iter().any(|p| near(p.x, width, width)),
        "right edge"
    );
    assert!(centres.iter().any(|p| near(p.y, 0.0, height)), "top edge");
    assert!(
        centres.iter().any(|p| near(p.y, height, height)),
        "bottom edge"
    );
}
