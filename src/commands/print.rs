//! `benchvision print`: every target of a rig as a page to print at 1:1,
//! `<target>.svg` and `<target>.pdf` in the output folder.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use calib::printable::{print_sheet, PrintOptions};
use clap::Args;
use rig::{Rig, RigFile};

#[derive(Args, Debug, Clone)]
pub struct PrintArgs {
    /// The rig file.
    #[arg(long)]
    pub rig: PathBuf,
    /// The folder to write `<target>.svg` and `<target>.pdf` into (created
    /// when missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Print only this target (repeatable; default: every target).
    #[arg(long = "target")]
    pub targets: Vec<String>,
    /// White margin round the page's content, mm.
    #[arg(long, default_value_t = PrintOptions::default().margin_mm)]
    pub margin_mm: f64,
}

pub fn run(args: &PrintArgs) -> Result<()> {
    let rig = load_targets(&args.rig)?;
    for name in &args.targets {
        if rig.target(name).is_none() {
            bail!(
                "the rig has no target {name:?} (targets: {}): {}",
                rig.targets
                    .iter()
                    .map(|t| t.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                args.rig.display()
            );
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let options = PrintOptions {
        margin_mm: args.margin_mm,
    };
    for target in &rig.targets {
        if !args.targets.is_empty() && !args.targets.contains(&target.name) {
            continue;
        }
        let sheet = print_sheet(target, &options).with_context(|| {
            format!(
                "printing target {:?} of {}",
                target.name,
                args.rig.display()
            )
        })?;
        let svg_path = args.out.join(format!("{}.svg", target.name));
        let pdf_path = args.out.join(format!("{}.pdf", target.name));
        std::fs::write(&svg_path, sheet.to_svg())
            .with_context(|| format!("cannot write {}", svg_path.display()))?;
        std::fs::write(&pdf_path, sheet.to_pdf())
            .with_context(|| format!("cannot write {}", pdf_path.display()))?;
        println!(
            "{}: {} -> {}, {}",
            target.name,
            sheet.page.describe(),
            svg_path.display(),
            pdf_path.display()
        );
    }
    eprintln!("print at 100 % (actual size) and check the 100 mm ruler and the 50 mm square");
    Ok(())
}

/// The rig's targets, validated exactly as `Rig::load` does, without
/// reading the cameras' intrinsics: targets are printed before the cameras
/// are calibrated.
fn load_targets(path: &Path) -> Result<Rig> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut file: RigFile =
        toml::from_str(&text).with_context(|| format!("cannot parse {}", path.display()))?;
    file.cameras.clear();
    file.band = None;
    Ok(Rig::from_file(file, path)?)
}
