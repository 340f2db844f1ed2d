//! Markers stuck down by hand up to 8 mm off the rig's square (issue 12):
//! the tracker says so once per target and names `benchvision survey`; the
//! survey works on the small watch square from far views; tracking with
//! the surveyed rig is accurate again and silent.

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, render, stderr, text};
use datasets::score::ScoreReport;

fn track(scene: &std::path::Path, rig: &std::path::Path, name: &str) -> (String, ScoreReport) {
    let poses = scene.join(format!("{name}.jsonl"));
    let messages = common::track_front(rig, &scene.join("frames"), &poses);
    let report = common::score(
        &scene.join("truth.jsonl"),
        &poses,
        &scene.join(format!("{name}_score.json")),
    );
    (messages, report)
}

#[test]
fn misplaced_markers_are_flagged_once_and_surveyed_away() {
    let dir = tempfile::tempdir().unwrap();
    let scene = render(
        &dir.path().join("scene"),
        8,
        1302,
        &["--misplace-mm", "8", "--distance", "1.6:1.8"],
    );
    let rig = scene.join("rig.toml");
    let (messages, nominal) = track(&scene, &rig, "nominal");
    for target in ["robot_left", "robot_right", "watch"] {
        let flagged: Vec<&str> = messages
            .lines()
            .filter(|line| line.contains(&format!("front/{target}: its markers fit")))
            .collect();
        assert_eq!(flagged.len(), 1, "{target} flagged once: {messages}");
        assert!(
            flagged[0].contains(&format!("benchvision survey --rig {}", text(&rig)))
                && flagged[0].contains(&format!("--target {target}")),
            "the fix is named: {}",
            flagged[0]
        );
    }

    let surveyed = scene.join("surveyed.toml");
    let output = benchvision(&[
        "survey",
        "--rig",
        &text(&rig),
        "--input",
        &text(&scene.join("frames")),
        "--target",
        "watch",
        "--out",
        &text(&surveyed),
    ]);
    let printed = common::stdout(&output);
    assert!(
        output.status.success(),
        "survey failed: {}",
        stderr(&output)
    );
    assert!(
        printed.contains("from 8 views"),
        "every view that sees the watch is used: {printed}"
    );
    let (messages, after) = track(&scene, &surveyed, "surveyed");
    assert!(
        !messages.contains("front/watch: its markers fit"),
        "the surveyed watch is not flagged: {messages}"
    );
    let before_mm = nominal.targets["watch"].trans_mm.as_ref().unwrap().median;
    let after_mm = after.targets["watch"].trans_mm.as_ref().unwrap().median;
    eprintln!("watch median: nominal rig {before_mm:.2} mm, surveyed {after_mm:.2} mm");
    assert!(after_mm < 1.2, "surveyed watch {after_mm:.2} mm");
    assert!(after_mm < before_mm);
}
