//! Bad input gets one clear message naming the file and the problem, and a
//! non-zero exit; a corrupt frame in a sequence is skipped, never fatal.

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, render, stderr, text};

const INTRINSICS: &str = "%YAML:1.0\n---\nimage_width: 1920\nimage_height: 1080\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1400., 0., 960., 0., 1400., 540., 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n";

fn write_rig(dir: &std::path::Path, targets: &str) -> std::path::PathBuf {
    std::fs::write(dir.join("front.yaml"), INTRINSICS).unwrap();
    let rig = format!(
        "reference = \"table\"\n[[camera]]\nname = \"front\"\nintrinsics = \"front.yaml\"\n\n[[target]]\nname = \"table\"\nkind = \"charuco\"\ndictionary = \"DICT_5X5_1000\"\nsquares = [9, 6]\nsquare_length = 0.032\nmarker_length = 0.0265\nlayout = \"legacy\"\n{targets}"
    );
    let path = dir.join("rig.toml");
    std::fs::write(&path, rig).unwrap();
    path
}

fn track_fails_with(rig: &std::path::Path, input: &str, expected: &[&str]) {
    let output = benchvision(&[
        "track",
        "--rig",
        &text(rig),
        "--input",
        &format!("front={input}"),
    ]);
    let message = stderr(&output);
    assert!(!output.status.success(), "should fail: {message}");
    for part in expected {
        assert!(message.contains(part), "message {message:?} lacks {part:?}");
    }
}

#[test]
fn rejects_missing_rig_file_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.toml");
    track_fails_with(&missing, "frames", &["nope.toml", "cannot read"]);
}

#[test]
fn rejects_rig_with_unknown_dictionary() {
    let dir = tempfile::tempdir().unwrap();
    let rig = write_rig(
        dir.path(),
        "[[target]]\nname = \"robot_right\"\nkind = \"marker_square\"\ndictionary = \"DICT_9X9_50\"\nids = [0, 1, 2, 3]\nmarker_length = 0.14\nside = 0.5\n",
    );
    track_fails_with(
        &rig,
        "frames",
        &["unknown dictionary", "DICT_9X9_50", "rig.toml"],
    );
}

#[test]
fn rejects_rig_with_duplicate_marker_ids() {
    let dir = tempfile::tempdir().unwrap();
    let rig = write_rig(
        dir.path(),
        "[[target]]\nname = \"robot_right\"\nkind = \"marker_square\"\ndictionary = \"DICT_5X5_1000\"\nids = [26, 30, 31, 32]\nmarker_length = 0.14\nside = 0.5\n",
    );
    track_fails_with(
        &rig,
        "frames",
        &["marker id 26", "table", "robot_right", "rig.toml"],
    );
}

#[test]
fn rejects_marker_larger_than_its_square() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("front.yaml"), INTRINSICS).unwrap();
    let path = dir.path().join("rig.toml");
    std::fs::write(
        &path,
        "reference = \"table\"\n[[camera]]\nname = \"front\"\nintrinsics = \"front.yaml\"\n[[target]]\nname = \"table\"\nkind = \"charuco\"\ndictionary = \"DICT_5X5_1000\"\nsquares = [9, 6]\nsquare_length = 0.032\nmarker_length = 0.040\n",
    )
    .unwrap();
    track_fails_with(&path, "frames", &["does not fit in its square", "rig.toml"]);
}

#[test]
fn rejects_missing_input_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let rig = write_rig(dir.path(), "");
    let missing = dir.path().join("no_such_frames");
    track_fails_with(&rig, &text(&missing), &["no_such_frames"]);
}

#[test]
fn rejects_intrinsics_of_the_wrong_image_size() {
    let dir = tempfile::tempdir().unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let small = opencv::core::Mat::new_rows_cols_with_default(
        480,
        640,
        opencv::core::CV_8UC1,
        opencv::core::Scalar::all(128.0),
    )
    .unwrap();
    opencv::imgcodecs::imwrite(
        &text(&frames.join("000000.png")),
        &small,
        &opencv::core::Vector::new(),
    )
    .unwrap();
    let rig = write_rig(dir.path(), "");
    track_fails_with(
        &rig,
        &text(&frames),
        &["640×480", "1920×1080", "front.yaml"],
    );
}

#[test]
fn skips_unreadable_frame_and_keeps_neighbours() {
    let dir = tempfile::tempdir().unwrap();
    let scene = render(&dir.path().join("scene"), 3, 5, &[]);
    let frames = scene.join("frames");
    std::fs::write(frames.join("000001.png"), b"this is not a png").unwrap();
    let out = dir.path().join("poses.jsonl");
    let output = benchvision(&[
        "track",
        "--rig",
        &text(&scene.join("rig.toml")),
        "--input",
        &format!("front={}", text(&frames)),
        "--out",
        &text(&out),
    ]);
    let message = stderr(&output);
    assert!(output.status.success(), "{message}");
    assert!(
        message.contains("000001.png"),
        "the bad frame is named: {message}"
    );
    let lines: Vec<rig::FrameRecord> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    let frames_written: Vec<u64> = lines.iter().map(|record| record.frame).collect();
    assert_eq!(frames_written, vec![0, 1, 2], "every frame has its line");
    assert!(
        lines[1].poses.is_empty(),
        "no pose invented for the unreadable frame"
    );
    for neighbour in [0, 2] {
        assert!(
            lines[neighbour]
                .poses
                .iter()
                .any(|pose| pose.child == "robot_right"),
            "frame {neighbour} is still tracked"
        );
    }
}
