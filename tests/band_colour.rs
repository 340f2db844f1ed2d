//! `benchvision band-colour`: the band's colour learned from one image of
//! the empty board tracks as well as the hand-written model; an image with
//! nothing band-coloured is a clear error.

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, stderr, stdout, text};
use opencv::prelude::*;

fn render_band(dir: &std::path::Path, frames: &str, tools: &str) {
    let output = benchvision(&[
        "render",
        "--preset",
        "band",
        "--frames",
        frames,
        "--seed",
        "132",
        "--tools",
        tools,
        "--out",
        &text(dir),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
}

#[test]
fn a_colour_learned_from_the_empty_board_tracks_the_band() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene");
    let empty = dir.path().join("empty");
    render_band(&scene, "8", "0.5");
    // The same first view without tools: the empty board.
    render_band(&empty, "1", "0");
    let learned = scene.join("learned.toml");
    let output = benchvision(&[
        "band-colour",
        "--rig",
        &text(&scene.join("rig.toml")),
        "--image",
        &text(&empty.join("frames/000000.png")),
        "--out",
        &text(&learned),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    eprintln!("{}", stdout(&output));
    let poses = scene.join("poses.jsonl");
    let output = benchvision(&[
        "track",
        "--rig",
        &text(&learned),
        "--input",
        &format!("top={}", text(&scene.join("frames"))),
        "--out",
        &text(&poses),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let report = scene.join("score.json");
    let output = benchvision(&[
        "score",
        "--truth",
        &text(&scene.join("truth_band.jsonl")),
        "--poses",
        &text(&poses),
        "--json",
        &text(&report),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let score: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let band = &score["band"];
    eprintln!("with the learned colour: {band}");
    assert_eq!(band["tracked"], 8);
    assert!(band["mean_mm"]["max"].as_f64().unwrap() <= 0.5);
    assert!(band["hausdorff_mm"]["max"].as_f64().unwrap() <= 3.0);
    assert!(band["iou_min"].as_f64().unwrap() >= 0.98);
    assert!(band["peg_states_right"].as_f64().unwrap() >= 0.99);
}

#[test]
fn an_image_without_band_colour_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene");
    render_band(&scene, "1", "0");
    // The same image drained of colour.
    let image = opencv::imgcodecs::imread(
        &text(&scene.join("frames/000000.png")),
        opencv::imgcodecs::IMREAD_GRAYSCALE,
    )
    .unwrap();
    assert!(!image.empty());
    let gray = dir.path().join("gray.png");
    opencv::imgcodecs::imwrite(&text(&gray), &image, &opencv::core::Vector::new()).unwrap();
    let output = benchvision(&[
        "band-colour",
        "--rig",
        &text(&scene.join("rig.toml")),
        "--image",
        &text(&gray),
        "--out",
        &text(&dir.path().join("learned.toml")),
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("no band colour learned") && message.contains("gray.png"),
        "{message}"
    );
    assert!(!dir.path().join("learned.toml").exists());
}
