//! `benchvision render`: a synthetic benchmark scene with ground truth.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use datasets::presets::sahr::HandMotion;
use datasets::{MarkerMisplacement, SahrOptions, Slide, ViewRanges};

/// The frame rate of moving sahr scenes (`--slide`, `--hand-motion`).
const RENDER_FPS: f64 = 30.0;
use rig::CharucoLayout;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Preset {
    /// The benchmark's front-camera scene: legacy 9×6 table board, two robot
    /// bases and the watch base.
    Sahr,
    /// The rubber-band task's top-camera scene: band board, pegs, a red band
    /// round changing pegs, occluding tools (writes truth_band.jsonl).
    Band,
    /// Views of a 9×7 ChArUco board (`board`) for intrinsics calibration,
    /// reaching every part of the image; cam.yaml holds the true intrinsics.
    Calibration,
    /// Views of the calibration board from a robot (camera `cam`, target
    /// `board`): robot_poses.csv holds the noisy base_from_flange, truth.json
    /// the true hand-eye transforms.
    HandEye,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Setup {
    /// The camera on the flange, the board on the table.
    EyeInHand,
    /// The camera fixed, the board in the gripper.
    EyeToHand,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Layout {
    Legacy,
    Opencv,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    #[arg(long, value_enum, default_value = "sahr")]
    pub preset: Preset,
    /// Number of frames.
    #[arg(long, default_value_t = 10)]
    pub frames: u32,
    /// Seed of everything random: the same seed renders the same scene.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder: frames/, rig.toml, front.yaml, truth.jsonl.
    #[arg(long)]
    pub out: PathBuf,
    /// A random realistic lens distortion.
    #[arg(long)]
    pub distortion: bool,
    /// Sahr preset: the frames as a WIDTHxHEIGHT camera of the same lens sees
    /// them, e.g. 1280x720 or 960x540: rendered at 1920×1080, then
    /// area-downscaled, with front.yaml scaled about the pixel centres.
    #[arg(long, value_name = "WIDTHxHEIGHT", value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Sahr preset: range of the camera's distance to the table board,
    /// metres, MIN:MAX (default 0.9:1.8; the benchmark's front camera sits
    /// at 1.6:1.8).
    #[arg(long, value_name = "MIN:MAX", value_parser = parse_range)]
    pub distance: Option<(f64, f64)>,
    /// Sahr preset: range of the camera's elevation above the table plane,
    /// degrees, MIN:MAX (default 35:75; lower is more oblique).
    #[arg(long, value_name = "MIN:MAX", value_parser = parse_range)]
    pub elevation: Option<(f64, f64)>,
    /// ChArUco layout of the table board.
    #[arg(long, value_enum, default_value = "legacy")]
    pub layout: Layout,
    /// The same view in every frame (for jitter).
    #[arg(long = "static")]
    pub static_camera: bool,
    /// Probability per square and frame that one marker is covered.
    #[arg(long, default_value_t = 0.0)]
    pub occlude: f64,
    /// Probability per frame that robot_left or the watch is absent.
    #[arg(long, default_value_t = 0.0)]
    pub absent: f64,
    /// Stick the squares' markers down by hand: up to this far from their
    /// nominal place, mm (rig.toml still describes the nominal squares).
    #[arg(long)]
    pub misplace_mm: Option<f64>,
    /// With --misplace-mm: largest in-plane turn, degrees.
    #[arg(long, default_value_t = 3.0)]
    pub misplace_deg: f64,
    /// Sahr preset: robot_right slides 10 cm along the table's x axis in
    /// 0.8 s after 1 s at rest (frames at 30 Hz; the camera is static).
    #[arg(long)]
    pub slide: bool,
    /// Sahr preset: the watch base is carried by hand (a smooth 6-DoF
    /// wobble: ±2 cm, lifted up to 2 cm, ±12° tilts, ±25° turn) in front of
    /// a static camera, 30 Hz.
    #[arg(long)]
    pub hand_motion: bool,
    /// Sahr preset: also write what a 120 Hz OptiTrack would have recorded
    /// (`mocap.csv`, Motive's layout: its own clock, started 237.3 ms before
    /// the first frame, its own
    /// world, rigid bodies off the targets, noise, dropouts) and the answers
    /// (`mocap_truth.json`), for `benchvision audit`.
    #[arg(long)]
    pub mocap: bool,
    /// With --mocap: the mocap's noise per axis, 1σ, millimetres (its
    /// rotation noise is 0.02° per 0.1 mm).
    #[arg(long, default_value_t = 0.1)]
    pub mocap_noise_mm: f64,
    /// Band preset: probability per frame that a tool hides part of the band
    /// (half of it that a second one does too).
    #[arg(long, default_value_t = 0.3)]
    pub tools: f64,
    /// Band preset: every tool is a gripper with band-coloured jaws (only
    /// the gripper tips in gripper_tips.jsonl tell them from the band).
    #[arg(long)]
    pub red_jaws: bool,
    /// Band preset: band-coloured rings lying on the table beside the
    /// board in every frame (clutter that looks like the band).
    #[arg(long, default_value_t = 0)]
    pub band_clutter: u32,
    /// Band preset: a gripper pulls the band outward between two of its
    /// pegs, deeper each frame of a shape, its palm hiding the apex.
    #[arg(long)]
    pub band_pull: bool,
    /// Band preset: the band board's colour, linear RGB 0–1 (e.g. 1,0.55,0.45
    /// for a salmon board).
    #[arg(long, value_name = "R,G,B", default_value = "1,1,1", value_parser = parse_colour)]
    pub board_colour: [f32; 3],
    /// Band preset: range of the sensor gain drawn per frame, LOW:HIGH
    /// (lighting that changes from frame to frame when wide).
    #[arg(long, value_name = "LOW:HIGH", default_value = "180:215", value_parser = parse_range)]
    pub gain: (f64, f64),
    /// Band preset: consecutive frames showing one band shape.
    #[arg(long, default_value_t = 2)]
    pub frames_per_shape: u32,
    /// Hand-eye preset: where the camera is.
    #[arg(long, value_enum, default_value = "eye-in-hand")]
    pub setup: Setup,
    /// Hand-eye preset: every relative rotation about one axis (degenerate).
    #[arg(long)]
    pub single_axis: bool,
    /// `--preset calibration`: a Kalibr AprilGrid (6 × 5 tags of 33 mm,
    /// spacing 0.3) instead of the ChArUco board; `aprilgrid.yaml` is
    /// written beside the rig.
    #[arg(long)]
    pub aprilgrid: bool,
    /// Sahr preset: print a marker square in another dictionary, e.g.
    /// `robot_right=tag36h11` (an AprilTag family or an OpenCV dictionary);
    /// repeat for several squares.
    #[arg(long = "square-dictionary", value_name = "SQUARE=DICTIONARY")]
    pub square_dictionaries: Vec<String>,
}

impl RenderArgs {
    pub fn options(&self) -> Result<SahrOptions> {
        if !(0.0..=1.0).contains(&self.occlude) || !(0.0..=1.0).contains(&self.absent) {
            bail!("--occlude and --absent are probabilities in [0, 1]");
        }
        let defaults = SahrOptions::default();
        let mut square_dictionaries = Vec::new();
        for pair in &self.square_dictionaries {
            let Some((square, dictionary)) = pair.split_once('=') else {
                bail!("--square-dictionary {pair:?}: expected SQUARE=DICTIONARY, e.g. robot_right=tag36h11");
            };
            square_dictionaries.push((square.to_string(), dictionary.to_string()));
        }
        Ok(SahrOptions {
            frames: self.frames,
            seed: self.seed,
            distortion: self.distortion,
            layout: match self.layout {
                Layout::Legacy => CharucoLayout::Legacy,
                Layout::Opencv => CharucoLayout::OpenCv,
            },
            static_camera: self.static_camera || self.slide || self.hand_motion,
            occlude_one_marker: self.occlude,
            absent_probability: self.absent,
            slide: self.slide.then(Slide::ten_centimetres),
            hand_motion: self
                .hand_motion
                .then(|| HandMotion::watch_in_hand(RENDER_FPS)),
            misplaced_markers: self.misplace_mm.map(|mm| MarkerMisplacement {
                max_shift_m: mm / 1e3,
                max_yaw_deg: self.misplace_deg,
                max_tilt_deg: 0.5,
            }),
            square_dictionaries,
            output_size: self.resolution,
            view: ViewRanges {
                distance_m: self.distance.unwrap_or(defaults.view.distance_m),
                elevation_deg: self.elevation.unwrap_or(defaults.view.elevation_deg),
                ..defaults.view
            },
            ..defaults
        })
    }
}

/// `1.6:1.8` → (1.6, 1.8).
fn parse_range(text: &str) -> Result<(f64, f64), String> {
    let invalid = || format!("{text:?} is not MIN:MAX (e.g. 1.6:1.8)");
    let (low, high) = text.split_once(':').ok_or_else(invalid)?;
    let low: f64 = low.trim().parse().map_err(|_| invalid())?;
    let high: f64 = high.trim().parse().map_err(|_| invalid())?;
    if !(low.is_finite() && high.is_finite() && low <= high) {
        return Err(invalid());
    }
    Ok((low, high))
}

/// `1,0.55,0.45` → [1.0, 0.55, 0.45] (linear RGB, each 0–1).
fn parse_colour(text: &str) -> Result<[f32; 3], String> {
    let invalid = || format!("{text:?} is not R,G,B with each 0–1 (e.g. 1,0.55,0.45)");
    let values: Vec<f32> = text
        .split(',')
        .map(|part| part.trim().parse::<f32>().map_err(|_| invalid()))
        .collect::<Result<_, _>>()?;
    match values[..] {
        [r, g, b] if [r, g, b].iter().all(|v| (0.0..=1.0).contains(v)) => Ok([r, g, b]),
        _ => Err(invalid()),
    }
}

/// `1280x720` → (1280, 720).
fn parse_resolution(text: &str) -> Result<(u32, u32), String> {
    let invalid = || format!("{text:?} is not WIDTHxHEIGHT (e.g. 1280x720)");
    let (width, height) = text.split_once(['x', 'X', '×']).ok_or_else(invalid)?;
    let width: u32 = width.trim().parse().map_err(|_| invalid())?;
    let height: u32 = height.trim().parse().map_err(|_| invalid())?;
    Ok((width, height))
}

pub fn run(args: &RenderArgs) -> Result<()> {
    if args.resolution.is_some() && !matches!(args.preset, Preset::Sahr) {
        bail!("--resolution applies to --preset sahr only");
    }
    if let Preset::Calibration = args.preset {
        use datasets::presets::calibration::{
            calibration_board, write_calibration_scene, CalibrationOptions,
        };
        let options = CalibrationOptions {
            frames: args.frames,
            seed: args.seed,
            distortion: args.distortion,
            board: calibration_board(args.options()?.layout),
            aprilgrid: args
                .aprilgrid
                .then(datasets::presets::calibration::calibration_aprilgrid),
            ..Default::default()
        };
        let summary = write_calibration_scene(&args.out, &options)?;
        eprintln!(
            "rendered {} calibration frames: {} (rig {}, true intrinsics {})",
            summary.frame_paths.len(),
            args.out.join("frames").display(),
            summary.rig_path.display(),
            summary.intrinsics_path.display()
        );
        return Ok(());
    }
    if let Preset::HandEye = args.preset {
        use datasets::presets::hand_eye::{write_hand_eye_scene, HandEyeOptions, HandEyeSetup};
        let options = HandEyeOptions {
            frames: args.frames,
            seed: args.seed,
            setup: match args.setup {
                Setup::EyeInHand => HandEyeSetup::EyeInHand,
                Setup::EyeToHand => HandEyeSetup::EyeToHand,
            },
            single_axis: args.single_axis,
            distortion: args.distortion,
            layout: args.options()?.layout,
            ..Default::default()
        };
        let summary = write_hand_eye_scene(&args.out, &options)?;
        eprintln!(
            "rendered {} hand-eye frames ({}): {} (rig {}, robot poses {}, truth {})",
            summary.frame_paths.len(),
            options.setup.name(),
            args.out.join("frames").display(),
            summary.rig_path.display(),
            summary.robot_poses_path.display(),
            summary.hand_eye_truth_path.display()
        );
        return Ok(());
    }
    if let Preset::Band = args.preset {
        let options = datasets::presets::band::BandOptions {
            frames: args.frames,
            seed: args.seed,
            static_camera: args.static_camera,
            tool_probability: args.tools,
            band_coloured_jaws: args.red_jaws,
            band_coloured_clutter: args.band_clutter,
            band_pull: args.band_pull,
            frames_per_shape: args.frames_per_shape,
            board_colour: args.board_colour,
            gain_range: args.gain,
            ..Default::default()
        };
        let summary = datasets::presets::band::write_band_scene(&args.out, &options)?;
        eprintln!(
            "rendered {} band frames: {} (rig {}, truth {})",
            summary.frame_paths.len(),
            args.out.join("frames").display(),
            summary.rig_path.display(),
            summary.truth_path.display()
        );
        return Ok(());
    }
    let options = args.options()?;
    let summary = datasets::write_scene(&args.out, &options)?;
    eprintln!(
        "rendered {} frames: {} (rig {}, truth {})",
        summary.frame_paths.len(),
        args.out.join("frames").display(),
        summary.rig_path.display(),
        summary.truth_path.display()
    );
    if args.mocap {
        if !(args.mocap_noise_mm >= 0.0 && args.mocap_noise_mm.is_finite()) {
            bail!("--mocap-noise-mm must be a number ≥ 0");
        }
        let stream = datasets::presets::mocap_stream::MocapStreamOptions {
            noise_m: args.mocap_noise_mm * 1e-3,
            noise_rad: (0.2 * args.mocap_noise_mm).to_radians(),
            ..datasets::presets::mocap_stream::MocapStreamOptions::optitrack_beside_the_table(
                args.seed,
            )
        };
        let (csv, truth) = datasets::presets::mocap_stream::write_mocap_stream(
            &args.out, &options, RENDER_FPS, &stream,
        )?;
        eprintln!(
            "simulated mocap: {} (answers {}); the frames are {RENDER_FPS} Hz: track with --fps {RENDER_FPS}",
            csv.display(),
            truth.display()
        );
    }
    Ok(())
}
