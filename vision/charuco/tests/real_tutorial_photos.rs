//! Parity on the real OpenCV tutorial photos of `../shared/data/real`:
//! our marker corners against OpenCV's own test ("gold") corners, and our
//! ChArUco corners against plain OpenCV 4.6 `interpolateCornersCharuco` with
//! the camera matrix. Skips, visibly, when `../shared` is not there.

mod common;

use std::path::{Path, PathBuf};

use charuco::{DetectorParams, RigDetector, TargetOutcome};
use nalgebra::Point2;
use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;

fn tutorial_folder() -> Option<PathBuf> {
    common::shared_folder("data/real/opencv-aruco-tutorial-4.6.0")
}

/// The tutorial board: 5×7 squares, DICT_6X6_250, 0.04 / 0.02 m.
fn tutorial_rig(folder: &Path) -> (tempfile::TempDir, rig::Rig) {
    let dir = tempfile::tempdir().expect("temp dir");
    let intrinsics = folder.join("params/tutorial_camera_charuco.yml");
    let text = format!(
        "reference = \"board\"\n[[camera]]\nname = \"webcam\"\nintrinsics = {:?}\n\n[[target]]\nname = \"board\"\nkind = \"charuco\"\ndictionary = \"DICT_6X6_250\"\nsquares = [5, 7]\nsquare_length = 0.04\nmarker_length = 0.02\n",
        intrinsics.display().to_string()
    );
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, text).expect("write rig");
    let rig = rig::Rig::load(&path).expect("valid rig");
    (dir, rig)
}

fn gold_markers(folder: &Path, set: &str) -> Vec<(u32, [Point2<f64>; 4])> {
    let text = std::fs::read_to_string(folder.join("gold_corners.json")).expect("gold file");
    let gold: serde_json::Value = serde_json::from_str(&text).expect("json");
    gold["sets"][set]["markers"]
        .as_array()
        .expect("markers")
        .iter()
        .map(|marker| {
            let id = marker["id"].as_u64().expect("id") as u32;
            let corners = std::array::from_fn(|k| {
                let c = &marker["corners"][k];
                Point2::new(c[0].as_f64().expect("x"), c[1].as_f64().expect("y"))
            });
            (id, corners)
        })
        .collect()
}

fn read_image(path: &Path) -> Mat {
    opencv::imgcodecs::imread(&path.to_string_lossy(), opencv::imgcodecs::IMREAD_COLOR)
        .expect("image")
}

/// OpenCV's gold corners are contour-polygon vertices (CORNER_REFINE_NONE):
/// whole pixels on the outermost *dark* pixels, so every gold marker is
/// drawn about one pixel too small (PARITY.md; the chessboard corners of the
/// same board confirm our outline to 0.1 px). This returns the worst
/// per-coordinate difference raw, the mean outward shift of ours against
/// gold, and the worst difference once that one shift is removed.
fn compare_with_gold(
    found: &[charuco::MarkerDetection],
    gold: &[(u32, [Point2<f64>; 4])],
    label: &str,
) -> (f64, f64, f64) {
    let mut pairs = Vec::new();
    for (id, gold_corners) in gold {
        let Some(ours) = found.iter().find(|m| m.id == *id) else {
            panic!(
                "{label}: gold marker {id} not found ({} found)",
                found.len()
            );
        };
        let centre = gold_corners
            .iter()
            .fold(nalgebra::Vector2::zeros(), |s, c| s + c.coords)
            / 4.0;
        for (mine, theirs) in ours.corners_px.iter().zip(gold_corners) {
            let outward = (theirs.coords - centre).normalize();
            pairs.push((mine - theirs, outward));
        }
    }
    let raw = pairs.iter().map(|(d, _)| d.abs().max()).fold(0.0, f64::max);
    let shift = pairs.iter().map(|(d, outward)| d.dot(outward)).sum::<f64>() / pairs.len() as f64;
    let corrected = pairs
        .iter()
        .map(|(d, outward)| (d - outward * shift).abs().max())
        .fold(0.0, f64::max);
    (raw, shift, corrected)
}

#[test]
fn charuco_marker_corners_match_opencv_gold_corners_within_one_pixel() {
    let Some(folder) = tutorial_folder() else {
        return;
    };
    let (_dir, rig) = tutorial_rig(&folder);
    let detector = RigDetector::new(&rig, "webcam", DetectorParams::default()).expect("detector");
    for (set, image) in [
        ("choriginal", "charuco/choriginal.jpg"),
        ("chocclusion_original", "charuco/chocclusion_original.jpg"),
    ] {
        let detections = detector
            .detect(&read_image(&folder.join(image)))
            .expect("detects");
        let gold = gold_markers(&folder, set);
        let (raw, shift, corrected) = compare_with_gold(&detections.markers, &gold, set);
        eprintln!(
            "{set}: {} gold markers all found; worst |ours − gold| {raw:.2} px raw, gold outline {shift:.2} px inside ours, {corrected:.2} px after that shift",
            gold.len()
        );
        assert!(
            corrected <= 1.0,
            "{set}: {corrected:.2} px after the systematic shift"
        );
        assert!(raw <= 1.5, "{set}: {raw:.2} px raw");
        assert!(
            shift > 0.0 && shift < 1.0,
            "{set}: systematic shift {shift:.2} px"
        );
    }
}

#[test]
fn charuco_corners_match_plain_opencv_within_three_quarters_of_a_pixel() {
    let Some(folder) = tutorial_folder() else {
        return;
    };
    let (_dir, rig) = tutorial_rig(&folder);
    let detector = RigDetector::new(&rig, "webcam", DetectorParams::default()).expect("detector");
    let camera = detector.camera();
    let matrix = Mat::from_slice_2d(&[
        [camera.fx, 0.0, camera.cx],
        [0.0, camera.fy, camera.cy],
        [0.0, 0.0, 1.0],
    ])
    .expect("K");
    let distortion = Mat::from_slice(&camera.distortion()[..5])
        .expect("D")
        .try_clone()
        .expect("D");
    let dictionary = charuco::opencv_dictionary(rig.targets[0].dictionary).expect("dict");
    let board = opencv::aruco::CharucoBoard::create(5, 7, 0.04, 0.02, &dictionary).expect("board");
    for image_name in [
        "charuco/choriginal.jpg",
        "charuco/chocclusion_original.jpg",
        "calibration/img_00.jpg",
        "calibration/img_02.jpg",
        "calibration/img_03.jpg",
    ] {
        let image = read_image(&folder.join(image_name));
        let ours = detector.detect(&image).expect("detects");
        let board_result = &ours.targets[0];
        assert!(
            matches!(board_result.outcome, TargetOutcome::Pose(_)),
            "{image_name}: {:?}",
            board_result.outcome
        );

        let mut corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        let mut rejected: Vector<Vector<Point2f>> = Vector::new();
        let params = opencv::aruco::DetectorParameters::create().expect("params");
        opencv::aruco::detect_markers(
            &image,
            &dictionary,
            &mut corners,
            &mut ids,
            &params,
            &mut rejected,
        )
        .expect("detectMarkers");
        let mut charuco_corners: Vector<Point2f> = Vector::new();
        let mut charuco_ids: Vector<i32> = Vector::new();
        opencv::aruco::interpolate_corners_charuco(
            &corners,
            &ids,
            &image,
            &board,
            &mut charuco_corners,
            &mut charuco_ids,
            &matrix,
            &distortion,
            2,
        )
        .expect("interpolate");
        let mut compared = 0;
        let mut worst: f64 = 0.0;
        let mut sum = nalgebra::Vector2::zeros();
        for (id, theirs) in charuco_ids.iter().zip(charuco_corners.iter()) {
            if let Some(mine) = board_result
                .charuco_corners
                .iter()
                .find(|c| c.id as i32 == id)
            {
                let difference = mine.pixel - Point2::new(f64::from(theirs.x), f64::from(theirs.y));
                worst = worst.max(difference.norm());
                sum += difference;
                compared += 1;
            }
        }
        let mean = sum / compared.max(1) as f64;
        eprintln!(
            "{image_name}: {} ours, {} OpenCV, {compared} compared, worst {worst:.2} px, mean ours − OpenCV ({:.2}, {:.2}) px",
            board_result.charuco_corners.len(),
            charuco_ids.len(),
            mean.x,
            mean.y
        );
        // OpenCV 4.6 adds half a pixel to every refined ChArUco corner
        // (pitfall 4, PARITY.md); compare once that known shift is removed.
        let mut worst_corrected: f64 = 0.0;
        for (id, theirs) in charuco_ids.iter().zip(charuco_corners.iter()) {
            if let Some(mine) = board_result
                .charuco_corners
                .iter()
                .find(|c| c.id as i32 == id)
            {
                let shifted = Point2::new(f64::from(theirs.x) - 0.5, f64::from(theirs.y) - 0.5);
                worst_corrected = worst_corrected.max((mine.pixel - shifted).norm());
            }
        }
        eprintln!("{image_name}: worst {worst_corrected:.2} px after OpenCV's half-pixel shift");
        assert!(
            compared >= 12,
            "{image_name}: only {compared} common corners"
        );
        assert!(
            worst_corrected <= 0.75,
            "{image_name}: worst {worst_corrected:.2} px"
        );
        assert!(worst <= 1.2, "{image_name}: worst raw {worst:.2} px");
        assert!(
            (mean.x + 0.5).abs() < 0.15 && (mean.y + 0.5).abs() < 0.15,
            "{image_name}: systematic shift ({:.2}, {:.2})",
            mean.x,
            mean.y
        );
    }
}

#[test]
fn single_markers_match_gold_corners_within_one_pixel() {
    let Some(folder) = tutorial_folder() else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let intrinsics = folder.join("params/tutorial_camera_charuco.yml");
    // The six loose markers as one marker_set (placement irrelevant here).
    let markers: Vec<String> = [40, 98, 62, 23, 124, 203]
        .iter()
        .enumerate()
        .map(|(k, id)| format!("{{ id = {id}, center = [{}, 0.0, 0.0] }}", k as f64 * 0.1))
        .collect();
    let text = format!(
        "reference = \"loose\"\n[[camera]]\nname = \"webcam\"\nintrinsics = {:?}\n[[target]]\nname = \"loose\"\nkind = \"marker_set\"\ndictionary = \"DICT_6X6_250\"\nmarker_length = 0.05\nmarkers = [{}]\n",
        intrinsics.display().to_string(),
        markers.join(", ")
    );
    let path: PathBuf = dir.path().join("rig.toml");
    std::fs::write(&path, text).expect("write");
    let rig = match rig::Rig::load(&path) {
        Ok(rig) => rig,
        Err(error) => panic!("{error}"),
    };
    let detector = RigDetector::new(&rig, "webcam", DetectorParams::default()).expect("detector");
    let image = read_image(&folder.join("singlemarkers/singlemarkersoriginal.jpg"));
    let detections = detector.detect(&image).expect("detects");
    let gold = gold_markers(&folder, "singlemarkersoriginal");
    let (raw, shift, corrected) = compare_with_gold(&detections.markers, &gold, "singlemarkers");
    eprintln!(
        "singlemarkers: worst {raw:.2} px raw, shift {shift:.2} px, {corrected:.2} px after it"
    );
    assert!(corrected <= 1.0 && raw <= 1.5);
}
