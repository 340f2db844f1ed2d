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

/// x of robot_right per frame in a JSON Lines file (poses or truth).
fn robot_right_x(path: &std::path::Path) -> std::collections::BTreeMap<u64, f64> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|line| {
            let record: serde_json::Value = serde_json::from_str(line).ok()?;
            let pose = record["poses"]
                .as_array()?
                .iter()
                .find(|p| p["child"] == "robot_right")?;
            Some((record["frame"].as_u64()?, pose["translation"][0].as_f64()?))
        })
        .collect()
}

#[test]
fn a_rendered_slide_is_followed_without_lag_and_settles() {
    let dir = tempfile::tempdir().unwrap();
    let scene = render(&dir.path().join("scene"), 75, 90, &["--slide"]);
    let raw = dir.path().join("raw.jsonl");
    let filtered = dir.path().join("filtered.jsonl");
    track(&scene, &raw, None);
    track(&scene, &filtered, Some("constant-velocity"));
    let truth = robot_right_x(&scene.join("truth.jsonl"));
    let start_x = truth[&0];
    // The slide: 10 cm in 0.8 s after 1 s at rest, half-cosine profile.
    let slid = |t: f64| {
        let s = ((t - 1.0) / 0.8).clamp(0.0, 1.0);
        0.05 * (1.0 - (std::f64::consts::PI * s).cos())
    };
    let mut jitters = Vec::new();
    for (name, path) in [("raw", &raw), ("filtered", &filtered)] {
        let x = robot_right_x(path);
        assert_eq!(x.len(), 75, "{name}: robot_right in every frame");
        let moving: Vec<(f64, f64)> = x
            .iter()
            .map(|(frame, x)| (*frame as f64 / 30.0, *x))
            .filter(|(t, _)| *t > 1.0 && *t < 1.8)
            .collect();
        let lag_ms = (0..300)
            .min_by(|a, b| {
                let cost = |ms: &i32| {
                    moving
                        .iter()
                        .map(|(t, x)| (x - start_x - slid(t - f64::from(*ms) / 1e3)).powi(2))
                        .sum::<f64>()
                };
                cost(a).total_cmp(&cost(b))
            })
            .unwrap();
        let rms_mm = 1e3
            * (moving
                .iter()
                .map(|(t, x)| (x - start_x - slid(*t)).powi(2))
                .sum::<f64>()
                / moving.len() as f64)
                .sqrt();
        let settled_ms = x
            .keys()
            .filter(|frame| **frame as f64 / 30.0 >= 1.8)
            .find(|frame| {
                x.range(**frame..)
                    .all(|(later, value)| (value - truth[later]).abs() < 2e-3)
            })
            .map(|frame| 1e3 * (*frame as f64 / 30.0 - 1.8))
            .unwrap();
        let rest: Vec<f64> = x
            .iter()
            .filter(|(frame, _)| **frame as f64 / 30.0 > 2.0)
            .map(|(frame, value)| value - truth[frame])
            .collect();
        let mean = rest.iter().sum::<f64>() / rest.len() as f64;
        let jitter_mm =
            1e3 * (rest.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / rest.len() as f64).sqrt();
        eprintln!(
            "{name}: lag {lag_ms} ms, RMS while moving {rms_mm:.3} mm, within 2 mm {settled_ms:.0} ms after the stop, jitter at rest {jitter_mm:.4} mm"
        );
        assert!(
            lag_ms <= 40 && rms_mm <= 1.5 && settled_ms <= 200.0,
            "{name}"
        );
        jitters.push(jitter_mm);
    }
    // At rest this close the raw poses jitter by ~0.01 mm; the filter must
    // not add any (it removes a third on the farther targets, see above).
    assert!(jitters[1] <= 1.05 * jitters[0], "{jitters:?}");
}
