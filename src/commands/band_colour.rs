//! `benchvision band-colour`: the band's HSV colour model learned from one
//! image of the band camera with the board empty of tools; writes the rig
//! back with the learned `color_hsv`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use charuco::{DetectorParams, RigDetector, TargetOutcome};
use clap::Args;

#[derive(Args, Debug, Clone)]
pub struct BandColourArgs {
    /// The rig with a `[band]` (its `color_hsv` is replaced).
    #[arg(long)]
    pub rig: PathBuf,
    /// One image of the band camera: the band on its pegs, no tools.
    #[arg(long)]
    pub image: PathBuf,
    /// Where to write the rig with the learned colour.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: &BandColourArgs) -> Result<()> {
    let rig = rig::Rig::load(&args.rig)?;
    let Some(band) = &rig.band else {
        bail!("the rig has no [band]: {}", args.rig.display());
    };
    let camera = &rig.cameras[band.camera].name;
    let image = opencv::imgcodecs::imread(
        &args.image.to_string_lossy(),
        opencv::imgcodecs::IMREAD_COLOR,
    )
    .with_context(|| format!("cannot read {}", args.image.display()))?;
    if opencv::prelude::MatTraitConst::empty(&image) {
        bail!("cannot read an image from {}", args.image.display());
    }
    let detector = RigDetector::new(&rig, camera, DetectorParams::default())?;
    let detections = detector
        .detect(&image)
        .with_context(|| format!("detecting in {}", args.image.display()))?;
    let board = &rig.targets[band.board].name;
    let TargetOutcome::Pose(estimate) = &detections.targets[band.board].outcome else {
        bail!(
            "the band camera {camera:?} does not see {board:?} in {}",
            args.image.display()
        );
    };
    let board_from_camera = estimate.camera_from_target.pose.inverse();
    let ranges = band_shape::learn_band_colour(&image, detector.camera(), &board_from_camera, band)
        .with_context(|| format!("learning the band's colour from {}", args.image.display()))?;
    let mut file = rig.file.clone();
    let entry = file.band.as_mut().context("the rig file has no [band]")?;
    entry.color_hsv = ranges.iter().map(|r| [r.low, r.high]).collect();
    // Paths in the written rig stay valid from its own folder.
    let out_folder = args.out.parent().map(PathBuf::from).unwrap_or_default();
    let rig_folder = args.rig.parent().map(PathBuf::from).unwrap_or_default();
    if out_folder != rig_folder {
        for camera in &mut file.cameras {
            camera.intrinsics = std::fs::canonicalize(rig_folder.join(&camera.intrinsics))
                .with_context(|| format!("cannot find {}", camera.intrinsics.display()))?;
        }
    }
    file.write(&args.out)?;
    for range in &ranges {
        println!(
            "color_hsv range: H {:.0}–{:.0}, S {:.0}–{:.0}, V {:.0}–{:.0}",
            range.low[0], range.high[0], range.low[1], range.high[1], range.low[2], range.high[2]
        );
    }
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
