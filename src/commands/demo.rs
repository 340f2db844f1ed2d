//! `benchvision demo`: the main job on the embedded default scene — render
//! the benchmark scene, track it, print the poses and the accuracy table.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use super::render::{Layout, Preset, RenderArgs, Setup};
use super::score::ScoreArgs;
use super::track::TrackArgs;

#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Working folder (default: target/benchvision-demo).
    #[arg(long, default_value = "target/benchvision-demo")]
    pub dir: PathBuf,
    /// Frames to render.
    #[arg(long, default_value_t = 12)]
    pub frames: u32,
    #[arg(long, default_value_t = 2026)]
    pub seed: u64,
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let scene = args.dir.join("scene");
    let render = RenderArgs {
        preset: Preset::Sahr,
        frames: args.frames,
        seed: args.seed,
        out: scene.clone(),
        distortion: true,
        resolution: None,
        distance: None,
        elevation: None,
        layout: Layout::Legacy,
        static_camera: false,
        occlude: 0.3,
        absent: 0.1,
        misplace_mm: None,
        misplace_deg: 0.0,
        tools: 0.0,
        red_jaws: false,
        band_clutter: 0,
        band_pull: false,
        frames_per_shape: 2,
        board_colour: [1.0, 1.0, 1.0],
        gain: (180.0, 215.0),
        slide: false,
        hand_motion: false,
        mocap: false,
        mocap_noise_mm: 0.1,
        setup: Setup::EyeInHand,
        single_axis: false,
        aprilgrid: false,
        square_dictionaries: Vec::new(),
    };
    super::render::run(&render)?;
    let poses = args.dir.join("poses.jsonl");
    let track = TrackArgs {
        rig: scene.join("rig.toml"),
        inputs: vec![("front".to_string(), scene.join("frames"))],
        fps: Some(30.0),
        run: super::track::RunOptions {
            out: Some(poses.clone()),
            annotate: Some(args.dir.join("annotated")),
            gripper_tips_tolerance: 0.02,
            filter_timeout: 0.5,
            ..Default::default()
        },
    };
    super::track::run(&track)?;
    println!("poses of frame 0 (table frame; translation m, rotation xyzw, 1σ mm / deg):");
    let text = std::fs::read_to_string(&poses)?;
    if let Some(first) = text.lines().next() {
        let record: rig::FrameRecord = serde_json::from_str(first)?;
        for pose in &record.poses {
            let sigma = pose
                .estimate()
                .map(|estimate| estimate.sigmas())
                .unwrap_or((f64::NAN, f64::NAN));
            println!(
                "  {:<12} t = [{:+.4}, {:+.4}, {:+.4}]  q = [{:+.4}, {:+.4}, {:+.4}, {:+.4}]  σ = {:.2} mm / {:.3}°",
                pose.child,
                pose.translation[0],
                pose.translation[1],
                pose.translation[2],
                pose.rotation[0],
                pose.rotation[1],
                pose.rotation[2],
                pose.rotation[3],
                1e3 * sigma.0,
                sigma.1.to_degrees()
            );
        }
    }
    println!(
        "\naccuracy against the rendered truth ({} frames):",
        args.frames
    );
    super::score::run(&ScoreArgs {
        truth: scene.join("truth.jsonl"),
        poses,
        json: Some(args.dir.join("score.json")),
    })?;
    println!(
        "\nfiles: {} (frames, rig, truth), {} (annotated frames)",
        scene.display(),
        args.dir.join("annotated").display()
    );
    Ok(())
}
