//! `benchvision score`: tracked poses against ground truth.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use datasets::score::{read_json_lines, score, ScoreReport};
use datasets::truth::TruthFrame;
use rig::FrameRecord;

#[derive(Args, Debug, Clone)]
pub struct ScoreArgs {
    /// Ground truth (`truth.jsonl` of `benchvision render`).
    #[arg(long)]
    pub truth: PathBuf,
    /// Tracked poses (`benchvision track` output).
    #[arg(long)]
    pub poses: PathBuf,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(args: &ScoreArgs) -> Result<ScoreReport> {
    let truth: Vec<TruthFrame> = read_json_lines(&args.truth)?;
    let poses: Vec<FrameRecord> = read_json_lines(&args.poses)?;
    let report = score(&truth, &poses);
    print!("{}", report.table());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(report)
}
