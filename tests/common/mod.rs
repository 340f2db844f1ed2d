//! A tiny harness for end-to-end tests of the `benchvision` binary.
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the binary with `args`; returns its output.
pub fn benchvision(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_benchvision"))
        .args(args)
        .output()
        .expect("benchvision runs")
}

pub fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

pub fn stdout(output: &Output) -> String {
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Renders a small sahr scene with the CLI into `dir`.
pub fn render(dir: &Path, frames: u32, seed: u64, extra: &[&str]) -> PathBuf {
    let frames = frames.to_string();
    let seed = seed.to_string();
    let out = dir.to_string_lossy().into_owned();
    let mut args = vec![
        "render", "--preset", "sahr", "--frames", &frames, "--seed", &seed, "--out", &out,
    ];
    args.extend_from_slice(extra);
    let output = benchvision(&args);
    assert!(
        output.status.success(),
        "render failed: {}",
        stderr(&output)
    );
    dir.to_path_buf()
}

/// The path as a `&str` for argument lists.
pub fn text(path: &Path) -> String {
    path.to_string_lossy().into_owned()
}

/// `../shared/<relative>` beside the checkout, or `None` after printing
/// `SKIPPED: …` (a user's fresh clone has no `../shared`).
pub fn shared_folder(relative: &str) -> Option<PathBuf> {
    let folder = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared")
        .join(relative);
    if folder.is_dir() {
        Some(folder)
    } else {
        eprintln!(
            "SKIPPED: {} not found (a fresh clone has no ../shared)",
            folder.display()
        );
        None
    }
}

/// The venv python with PyPI's mcap readers and writers
/// (`scripts/python-mcap.sh`), or `None` after printing `SKIPPED: …`.
pub fn python_with_mcap() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let output = Command::new("bash")
        .arg(root.join("scripts/python-mcap.sh"))
        .output()
        .ok()?;
    if !output.status.success() {
        eprintln!(
            "SKIPPED: the PyPI mcap packages cannot be installed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        return None;
    }
    Some(root.join(String::from_utf8_lossy(&output.stdout).trim()))
}

/// Every line of a JSON Lines file.
pub fn json_lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect()
}
pub mod opencv_reference;

/// `benchvision track` of a front camera's `frames` with `rig` into
/// `poses`; asserts success and returns what it said on stderr.
pub fn track_front(rig: &Path, frames: &Path, poses: &Path) -> String {
    let output = benchvision(&[
        "track",
        "--rig",
        &text(rig),
        "--input",
        &format!("front={}", text(frames)),
        "--out",
        &text(poses),
    ]);
    assert!(output.status.success(), "track failed: {}", stderr(&output));
    stderr(&output)
}

/// `benchvision score` of `poses` against `truth` (the table printed to
/// stderr, the report written to `json` and returned).
pub fn score(truth: &Path, poses: &Path, json: &Path) -> datasets::score::ScoreReport {
    let output = benchvision(&[
        "score",
        "--truth",
        &text(truth),
        "--poses",
        &text(poses),
        "--json",
        &text(json),
    ]);
    assert!(output.status.success(), "score failed: {}", stderr(&output));
    eprintln!("{}", stdout(&output));
    serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap()
}

/// An 8-bit gray image as an OpenCV matrix (a copy).
pub fn mat_of(image: &image::GrayImage) -> opencv::core::Mat {
    use opencv::prelude::*;
    let (width, height) = image.dimensions();
    opencv::core::Mat::new_rows_cols_with_data(height as i32, width as i32, image.as_raw())
        .unwrap()
        .try_clone()
        .unwrap()
}
