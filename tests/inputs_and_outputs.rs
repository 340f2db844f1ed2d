//! Video input with container timestamps, annotated frames, and the shipped
//! example rig.

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, render, stderr, text};
use opencv::prelude::*;

#[test]
fn tracks_a_video_with_stamps_from_the_container() {
    let dir = tempfile::tempdir().unwrap();
    let scene = render(&dir.path().join("scene"), 4, 77, &[]);
    let video = dir.path().join("front.avi");
    let fourcc = opencv::videoio::VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut writer = opencv::videoio::VideoWriter::new(
        &text(&video),
        fourcc,
        25.0,
        opencv::core::Size::new(1920, 1080),
        true,
    )
    .unwrap();
    assert!(
        writer.is_opened().unwrap(),
        "VideoWriter cannot open {}",
        video.display()
    );
    for frame in 0..4 {
        let image = opencv::imgcodecs::imread(
            &text(&scene.join("frames").join(format!("{frame:06}.png"))),
            opencv::imgcodecs::IMREAD_COLOR,
        )
        .unwrap();
        writer.write(&image).unwrap();
    }
    writer.release().unwrap();
    let out = dir.path().join("poses.jsonl");
    let output = benchvision(&[
        "track",
        "--rig",
        &text(&scene.join("rig.toml")),
        "--input",
        &format!("front={}", text(&video)),
        "--out",
        &text(&out),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let records: Vec<rig::FrameRecord> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 4);
    for (index, record) in records.iter().enumerate() {
        assert!(
            (record.stamp - index as f64 / 25.0).abs() < 1e-3,
            "stamp {} of frame {index}",
            record.stamp
        );
        assert!(
            record.poses.iter().any(|p| p.child == "front"),
            "frame {index} places the camera"
        );
    }
    let output = benchvision(&[
        "score",
        "--truth",
        &text(&scene.join("truth.jsonl")),
        "--poses",
        &text(&out),
    ]);
    assert!(output.status.success());
}

#[test]
fn annotate_writes_one_image_per_frame_and_camera() {
    let dir = tempfile::tempdir().unwrap();
    let scene = render(&dir.path().join("scene"), 2, 78, &[]);
    let annotated = dir.path().join("annotated");
    let output = benchvision(&[
        "track",
        "--rig",
        &text(&scene.join("rig.toml")),
        "--input",
        &format!("front={}", text(&scene.join("frames"))),
        "--out",
        &text(&dir.path().join("poses.jsonl")),
        "--annotate",
        &text(&annotated),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    for frame in 0..2 {
        let path = annotated.join("front").join(format!("{frame:06}.jpg"));
        let image =
            opencv::imgcodecs::imread(&text(&path), opencv::imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!(
            (image.cols(), image.rows()),
            (1920, 1080),
            "{}",
            path.display()
        );
    }
}

#[test]
fn shipped_sahr_rig_describes_the_rendered_benchmark_targets() {
    let shipped = rig::Rig::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/sahr/rig.toml"),
    )
    .unwrap();
    let rendered = datasets::presets::sahr::sahr_targets(rig::CharucoLayout::Legacy).unwrap();
    assert_eq!(
        shipped.targets, rendered,
        "rigs/sahr/rig.toml and the sahr preset disagree"
    );
    assert_eq!(shipped.reference, "table");
}

#[test]
fn band_rig_frames_carry_the_band_member() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("band");
    let output = benchvision(&[
        "render",
        "--preset",
        "band",
        "--frames",
        "2",
        "--seed",
        "12",
        "--out",
        &text(&scene),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let out = dir.path().join("poses.jsonl");
    let output = benchvision(&[
        "track",
        "--rig",
        &text(&scene.join("rig.toml")),
        "--input",
        &format!("top={}", text(&scene.join("frames"))),
        "--out",
        &text(&out),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for line in &lines {
        let band = &line["band"];
        assert_eq!(band["board"], "band_board");
        assert_eq!(band["camera"], "top");
        assert_eq!(band["status"], "tracked", "{band}");
        assert!(band["points"].as_array().unwrap().len() > 100);
        assert!(
            band["shape_error"]["iou"].as_f64().unwrap() > 0.98,
            "the first shape is the rig's target"
        );
        assert_eq!(band["target_reached"], true);
    }
    let json = dir.path().join("score.json");
    let output = benchvision(&[
        "score",
        "--truth",
        &text(&scene.join("truth_band.jsonl")),
        "--poses",
        &text(&out),
        "--json",
        &text(&json),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let band = &report["band"];
    assert_eq!(
        (band["frames"].as_u64(), band["tracked"].as_u64()),
        (Some(2), Some(2))
    );
    assert!(band["mean_mm"]["max"].as_f64().unwrap() < 0.5, "{band}");
    assert!(band["iou_min"].as_f64().unwrap() > 0.98, "{band}");
}
