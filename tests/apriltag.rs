//! AprilTag targets end to end (issue 7): rendered scenes with the robot
//! squares in tag36h11 and tag25h9 meet the ArUco squares' accuracy bars
//! (robots median ≤ 0.5 mm, p95 ≤ 2 mm, median ≤ 0.08°); bad AprilTag and
//! AprilGrid input gets a clear message naming the rig file.

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, render, stderr, text};
use datasets::score::ScoreReport;

fn track_and_score(scene: &std::path::Path) -> ScoreReport {
    let poses = scene.join("poses.jsonl");
    common::track_front(&scene.join("rig.toml"), &scene.join("frames"), &poses);
    common::score(
        &scene.join("truth.jsonl"),
        &poses,
        &scene.join("score.json"),
    )
}

#[test]
fn apriltag_robot_squares_meet_the_aruco_accuracy_bars() {
    for (seed, extra) in [
        (9701, &["--occlude", "0.3", "--absent", "0.15"][..]),
        (9702, &["--distortion", "--occlude", "0.3"][..]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let mut args = vec![
            "--square-dictionary",
            "robot_right=tag36h11",
            "--square-dictionary",
            "robot_left=tag25h9",
        ];
        args.extend_from_slice(extra);
        let scene = render(&dir.path().join("scene"), 16, seed, &args);
        let rig = std::fs::read_to_string(scene.join("rig.toml")).unwrap();
        assert!(rig.contains("\"tag36h11\"") && rig.contains("\"tag25h9\""));
        let report = track_and_score(&scene);
        for name in ["robot_right", "robot_left"] {
            let score = &report.targets[name];
            assert_eq!(
                score.false_poses, 0,
                "seed {seed}: {name} reported while absent"
            );
            let trans = score.trans_mm.as_ref().expect("poses");
            let rot = score.rot_deg.as_ref().expect("poses");
            eprintln!(
                "seed {seed} {name}: median {:.3} mm, p95 {:.3} mm, median {:.4}°",
                trans.median, trans.p95, rot.median
            );
            assert!(
                trans.median <= 0.5,
                "seed {seed}: {name} median {:.3} mm",
                trans.median
            );
            assert!(
                trans.p95 <= 2.0,
                "seed {seed}: {name} p95 {:.3} mm",
                trans.p95
            );
            assert!(
                rot.median <= 0.08,
                "seed {seed}: {name} median {:.4}°",
                rot.median
            );
        }
    }
}

const INTRINSICS: &str = "%YAML:1.0\n---\nimage_width: 1920\nimage_height: 1080\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1400., 0., 960., 0., 1400., 540., 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n";

fn write_rig(dir: &std::path::Path, targets: &str) -> std::path::PathBuf {
    std::fs::write(dir.join("front.yaml"), INTRINSICS).unwrap();
    let rig = format!(
        "reference = \"grid\"\n[[camera]]\nname = \"front\"\nintrinsics = \"front.yaml\"\n\n{targets}"
    );
    let path = dir.join("rig.toml");
    std::fs::write(&path, rig).unwrap();
    path
}

fn track_fails_with(rig: &std::path::Path, expected: &[&str]) {
    let frames = rig.parent().unwrap().join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let output = benchvision(&[
        "track",
        "--rig",
        &text(rig),
        "--input",
        &format!("front={}", text(&frames)),
    ]);
    let message = stderr(&output);
    assert!(!output.status.success(), "should fail: {message}");
    for part in expected {
        assert!(message.contains(part), "message {message:?} lacks {part:?}");
    }
}

#[test]
fn rejects_an_unknown_apriltag_family_naming_the_rig_file() {
    let dir = tempfile::tempdir().unwrap();
    let rig = write_rig(
        dir.path(),
        "[[target]]\nname = \"grid\"\nkind = \"marker_square\"\ndictionary = \"tag36h12\"\nids = [0, 1, 2, 3]\nmarker_length = 0.1\nside = 0.3\n",
    );
    track_fails_with(
        &rig,
        &["rig.toml", "unknown dictionary \"tag36h12\"", "tag36h11"],
    );
}

#[test]
fn rejects_an_aprilgrid_whose_spacing_cannot_hold_its_tags() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("april_6x6.yaml"),
        "target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.05\n",
    )
    .unwrap();
    let rig = write_rig(
        dir.path(),
        "[[target]]\nname = \"grid\"\nkind = \"aprilgrid\"\nkalibr = \"april_6x6.yaml\"\n",
    );
    track_fails_with(&rig, &["rig.toml", "tagSpacing 0.05", "between tags"]);
    let rig = write_rig(
        dir.path(),
        "[[target]]\nname = \"grid\"\nkind = \"aprilgrid\"\ntags = [6, 6]\ntag_size = 0.088\ntag_spacing = -0.2\n",
    );
    track_fails_with(&rig, &["rig.toml", "tagSpacing -0.2"]);
}

#[test]
fn reads_kalibr_target_yaml_as_is() {
    let dir = tempfile::tempdir().unwrap();
    // Kalibr's own file, comments and all.
    std::fs::write(
        dir.path().join("april_6x6.yaml"),
        "target_type: 'aprilgrid' #gridtype\ntagCols: 6               #number of apriltags\ntagRows: 6               #number of apriltags\ntagSize: 0.088           #size of apriltag, edge to edge [m]\ntagSpacing: 0.3          #ratio of space between tags to tagSize\n",
    )
    .unwrap();
    let rig_path = write_rig(
        dir.path(),
        "[[target]]\nname = \"grid\"\nkind = \"aprilgrid\"\nkalibr = \"april_6x6.yaml\"\n",
    );
    let rig = rig::Rig::load(&rig_path).unwrap();
    let grid = rig.targets[0].aprilgrid().unwrap();
    assert_eq!((grid.tag_cols, grid.tag_rows), (6, 6));
    assert!((grid.tag_size_m - 0.088).abs() < 1e-12 && (grid.tag_spacing - 0.3).abs() < 1e-12);
    assert_eq!(rig.targets[0].markers().len(), 36);
    // A YAML of another target type is refused, naming it.
    std::fs::write(
        dir.path().join("april_6x6.yaml"),
        "target_type: 'checkerboard'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n",
    )
    .unwrap();
    let error = rig::Rig::load(&rig_path).unwrap_err().to_string();
    assert!(
        error.contains("april_6x6.yaml") && error.contains("checkerboard"),
        "{error}"
    );
}
