//! `track --filter` end to end on a rendered static scene: every target
//! still reported in every measured frame, with less jitter and error than
//! the raw per-frame poses and an honest covariance.

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, render, stderr, text};

fn score(scene: &std::path::Path, poses: &std::path::Path) -> serde_json::Value {
    let report = poses.with_extension("score.json");
    let output = benchvision(&[
        "score",
        "--truth",
        &text(&scene.join("truth.jsonl")),
        "--poses",
        &text(poses),
        "--json",
        &text(&report),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap()
}

fn track(scene: &std::path::Path, out: &std::path::Path, filter: Option<&str>) {
    let mut args = vec![
        "track".to_string(),
        "--rig".into(),
        text(&scene.join("rig.toml")),
        "--input".into(),
        format!("front={}", text(&scene.join("frames"))),
        "--fps".into(),
        "30".into(),
        "--out".into(),
        text(out),
    ];
    if let Some(filter) = filter {
        args.push("--filter".into());
        args.push(filter.into());
    }
    let borrowed: Vec<&str> = args.iter().map(String::as_str).collect();
    let output = benchvision(&borrowed);
    assert!(output.status.success(), "{}", stderr(&output));
}

#[test]
fn filtered_poses_at_rest_jitter_less_than_the_raw_ones() {
    let dir = tempfile::tempdir().unwrap();
    let scene = render(&dir.path().join("scene"), 30, 88, &["--static"]);
    let raw = dir.path().join("raw.jsonl");
    let filtered = dir.path().join("filtered.jsonl");
    track(&scene, &raw, None);
    track(&scene, &filtered, Some("constant-pose"));
    let (raw, filtered) = (score(&scene, &raw), score(&scene, &filtered));
    for target in ["robot_left", "watch"] {
        let (before, after) = (&raw["targets"][target], &filtered["targets"][target]);
        let jitter = |s: &serde_json::Value| s["jitter_mm"].as_f64().unwrap();
        let median = |s: &serde_json::Value| s["trans_mm"]["median"].as_f64().unwrap();
        let nees = after["nees_mean"].as_f64().unwrap();
        eprintln!(
            "{target}: jitter {:.3} → {:.3} mm, median error {:.3} → {:.3} mm, NEES {nees:.2}",
            jitter(before),
            jitter(after),
            median(before),
            median(after)
        );
        assert_eq!(after["detected_frames"], before["detected_frames"]);
        assert!(jitter(after) < 0.8 * jitter(before));
        assert!(median(after) <= median(before));
        assert!((1.0..=12.0).contains(&nees), "NEES {nees:.2}");
    }
}
