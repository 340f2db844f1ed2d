//! Renders a short rubber-band sequence and reports the time per frame:
//! `cargo run -p datasets --example band_preview -- OUT_DIR [FRAMES]`.

use std::time::Instant;

use datasets::{BandOptions, BandRenderer};

fn main() {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "band_preview".into());
    let frames: u32 = args.next().and_then(|n| n.parse().ok()).unwrap_or(4);
    let options = BandOptions {
        frames,
        tool_probability: 0.5,
        ..BandOptions::default()
    };
    let renderer = BandRenderer::new(&options).expect("options are valid");
    for frame in 0..u64::from(frames) {
        let start = Instant::now();
        let rendered = renderer.render_frame(frame).expect("renders");
        println!(
            "frame {frame}: {}×{} RGB rendered in {:.3} s (visible fraction {:.3}, {} tools)",
            rendered.image.width(),
            rendered.image.height(),
            start.elapsed().as_secs_f64(),
            rendered.truth.visible_fraction,
            rendered.setup.tools
        );
    }
    let start = Instant::now();
    let summary = datasets::write_band_scene(std::path::Path::new(&out), &options).expect("writes");
    println!(
        "wrote {} frames to {out} in {:.2} s",
        summary.frame_paths.len(),
        start.elapsed().as_secs_f64()
    );
}
