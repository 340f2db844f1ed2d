//! `benchvision calibrate hand-eye`: the camera on (eye-in-hand) or beside
//! (eye-to-hand) a robot, from images of a target taken at known robot
//! poses, or from target poses given.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use calib::hand_eye::{
    read_robot_pose_folder, read_robot_poses, AngleUnit, LengthUnit, QuaternionOrder, RobotPose,
    RobotPoseOptions, RotationConvention,
};
use calib::intrinsics::Chessboard;
use calib::{
    calibrate_hand_eye, HandEyeOptions, HandEyeResult, HandEyeSetup, HandEyeView, Mounting,
    TargetObservation,
};
use charuco::{DetectorParams, LensKnowledge, PointObservation, RigDetector, TargetOutcome};
use clap::{Args, ValueEnum};
use geometry::{CameraModel, Covariance6, PoseWithCovariance};
use opencv::core::Mat;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Setup {
    /// The camera rides on the flange; the target stands still.
    EyeInHand,
    /// The camera stands still; the robot holds the target.
    EyeToHand,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Units {
    /// Metres.
    M,
    /// Millimetres.
    Mm,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum Rotation {
    /// Quaternion columns qx qy qz qw (unnamed numbers in that order).
    QuatXyzw,
    /// Quaternion, unnamed numbers in the order qw qx qy qz.
    QuatWxyz,
    /// Rotation vector rx ry rz, radians.
    AxisAngleRad,
    /// Rotation vector rx ry rz, degrees.
    AxisAngleDeg,
    /// ROS fixed-axis roll pitch yaw (R = Rz·Ry·Rx), radians.
    RpyRad,
    /// ROS fixed-axis roll pitch yaw, degrees.
    RpyDeg,
    /// A 4×4 row-major matrix (16 numbers or m00…m23 columns).
    Matrix,
}

#[derive(Args, Debug, Clone)]
pub struct HandEyeArgs {
    #[arg(long, value_enum)]
    pub setup: Setup,
    /// The rig naming the camera (with its intrinsics) and the target (not
    /// needed with --chessboard or --target-poses).
    #[arg(long, required_unless_present_any = ["intrinsics", "target_poses"])]
    pub rig: Option<PathBuf>,
    /// The camera's name (in the rig, and in the result).
    #[arg(long, default_value = "camera")]
    pub camera: String,
    /// The target's name (in the rig, and in the result).
    #[arg(long, default_value = "target")]
    pub target: String,
    /// Without a rig: the camera's intrinsics (OpenCV or ROS YAML).
    #[arg(long, requires = "chessboard")]
    pub intrinsics: Option<PathBuf>,
    /// Without a rig: a plain chessboard target of COLSxROWS inner corners.
    #[arg(long, requires = "square")]
    pub chessboard: Option<String>,
    /// The chessboard's square, metres.
    #[arg(long)]
    pub square: Option<f64>,
    /// The robot's base_from_flange per view: a CSV/JSON/YAML file or a
    /// folder of one YAML per pose.
    #[arg(long)]
    pub robot_poses: PathBuf,
    /// Length unit of the robot poses (never guessed).
    #[arg(long, value_enum)]
    pub units: Units,
    /// Rotation convention of the robot poses (never guessed).
    #[arg(long, value_enum)]
    pub rotation: Rotation,
    /// The images, one per robot pose (paired by file stem when the poses
    /// name frames that are image stems, else in sorted order).
    #[arg(long, required_unless_present = "target_poses")]
    pub input: Option<PathBuf>,
    /// Instead of images: camera_from_target per view, in the robot-pose
    /// file format (same units and rotation convention).
    #[arg(long, conflicts_with = "input")]
    pub target_poses: Option<PathBuf>,
    /// Standard deviation of given target poses, mm and degrees.
    #[arg(long, default_value_t = 1.0)]
    pub target_pose_sigma_mm: f64,
    #[arg(long, default_value_t = 0.1)]
    pub target_pose_sigma_deg: f64,
    /// Standard deviation of the robot's poses, mm and degrees.
    #[arg(long, default_value_t = 0.1)]
    pub robot_sigma_mm: f64,
    #[arg(long, default_value_t = 0.01)]
    pub robot_sigma_deg: f64,
    /// Refine the lens jointly with the hand-eye transforms (images only),
    /// its calibrated values as the prior (their σ from the intrinsics'
    /// JSON report beside the YAML when there is one); writes
    /// `<stem>.intrinsics.yaml`.
    #[arg(long, conflicts_with = "target_poses")]
    pub refine_lens: bool,
    /// How the target's markers are printed.
    #[arg(long, value_enum, default_value = "black-on-white")]
    pub polarity: super::calibrate_extrinsics::Polarity,
    /// The result JSON (contract section 4); `<stem>.yaml` is written too.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: &HandEyeArgs) -> Result<HandEyeResult> {
    let options = RobotPoseOptions::new(
        match args.units {
            Units::M => LengthUnit::Metres,
            Units::Mm => LengthUnit::Millimetres,
        },
        match args.rotation {
            Rotation::QuatXyzw => RotationConvention::Quaternion(QuaternionOrder::Xyzw),
            Rotation::QuatWxyz => RotationConvention::Quaternion(QuaternionOrder::Wxyz),
            Rotation::AxisAngleRad => RotationConvention::AxisAngle(AngleUnit::Radians),
            Rotation::AxisAngleDeg => RotationConvention::AxisAngle(AngleUnit::Degrees),
            Rotation::RpyRad => RotationConvention::RollPitchYaw(AngleUnit::Radians),
            Rotation::RpyDeg => RotationConvention::RollPitchYaw(AngleUnit::Degrees),
            Rotation::Matrix => RotationConvention::Matrix,
        },
    );
    let robot_poses = read_poses(&args.robot_poses, &options)?;
    let mounting = match args.setup {
        Setup::EyeInHand => Mounting::EyeInHand,
        Setup::EyeToHand => Mounting::EyeToHand,
    };
    let (views, camera) = match (&args.input, &args.target_poses) {
        (_, Some(target_poses)) => (
            given_pose_views(&robot_poses, args, target_poses, &options)?,
            None,
        ),
        (Some(input), None) => {
            let (views, camera) = image_views(&robot_poses, args, input)?;
            (views, Some(camera))
        }
        (None, None) => bail!("--input (images) or --target-poses is required"),
    };
    let lens_sigmas = match (&camera, args.refine_lens) {
        (Some(camera), true) => Some(lens_sigmas(args, camera)?),
        (None, true) => bail!("--refine-lens needs images (--input)"),
        _ => None,
    };
    let hand_eye_options = HandEyeOptions {
        robot_translation_sigma_m: args.robot_sigma_mm / 1e3,
        robot_rotation_sigma_rad: args.robot_sigma_deg.to_radians(),
        lens_sigmas,
        ..HandEyeOptions::default()
    };
    let setup = HandEyeSetup::new(mounting, &args.camera, &args.target);
    let result = calibrate_hand_eye(&setup, &views, camera.as_ref(), &hand_eye_options)
        .with_context(|| format!("hand-eye calibration from {}", args.robot_poses.display()))?;
    println!("{}", result.comparison_table());
    for warning in &result.warnings {
        eprintln!("warning: {warning}");
    }
    write_outputs(&result, &args.out)?;
    if let Some(lens) = &result.refined_camera {
        write_lens(lens, args)?;
    }
    Ok(result)
}

/// The intrinsics file the camera's lens came from.
fn intrinsics_path(args: &HandEyeArgs) -> Result<PathBuf> {
    match (&args.intrinsics, &args.rig) {
        (Some(path), _) => Ok(path.clone()),
        (None, Some(rig_path)) => {
            let rig = rig::Rig::load(rig_path)?;
            let camera = rig
                .camera(&args.camera)
                .with_context(|| format!("no camera {:?}: {}", args.camera, rig_path.display()))?;
            Ok(camera.intrinsics_path.clone())
        }
        (None, None) => bail!("no intrinsics file"),
    }
}

/// The lens prior's σ: the intrinsics report's standard deviations when
/// `calibrate intrinsics` wrote one beside the YAML, else loose defaults
/// (2 % of the focal and of the image, 0.1 on the radial terms).
fn lens_sigmas(args: &HandEyeArgs, camera: &CameraModel) -> Result<[f64; 9]> {
    const NAMES: [&str; 9] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];
    let path = intrinsics_path(args)?;
    let report = path.with_extension("json");
    if let Ok(text) = std::fs::read_to_string(&report) {
        let json: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("cannot parse {}", report.display()))?;
        let sigmas: Option<Vec<f64>> = NAMES
            .iter()
            .map(|name| json["std_deviations"][name].as_f64().filter(|s| *s > 0.0))
            .collect();
        if let Some(sigmas) = sigmas {
            eprintln!("lens prior: the σ of {}", report.display());
            return Ok(std::array::from_fn(|i| sigmas[i]));
        }
    }
    let focal = 0.02 * camera.fx.max(camera.fy);
    let centre = 0.02 * 2.0 * camera.cx.max(camera.cy);
    eprintln!(
        "lens prior: loose defaults (no intrinsics report {})",
        report.display()
    );
    Ok([focal, focal, centre, centre, 0.1, 0.1, 0.005, 0.005, 0.1])
}

/// Writes the refined lens as OpenCV FileStorage YAML beside the result.
fn write_lens(lens: &CameraModel, args: &HandEyeArgs) -> Result<()> {
    let given = rig::Intrinsics::load(&intrinsics_path(args)?)?;
    let intrinsics = rig::Intrinsics {
        camera_matrix: nalgebra::Matrix3::new(
            lens.fx, 0.0, lens.cx, 0.0, lens.fy, lens.cy, 0.0, 0.0, 1.0,
        ),
        distortion: lens.distortion()[..5].to_vec(),
        ..given
    };
    let path = PathBuf::from(format!(
        "{}.intrinsics.yaml",
        args.out.with_extension("").display()
    ));
    intrinsics.write_opencv_yaml(&path)?;
    eprintln!(
        "refined lens: fx {:.2} fy {:.2} cx {:.2} cy {:.2}; wrote {}",
        lens.fx,
        lens.fy,
        lens.cx,
        lens.cy,
        path.display()
    );
    Ok(())
}

fn read_poses(path: &Path, options: &RobotPoseOptions) -> Result<Vec<RobotPose>> {
    let poses = if path.is_dir() {
        read_robot_pose_folder(path, options)?
    } else {
        read_robot_poses(path, options)?
    };
    Ok(poses)
}

/// Views from given target poses, paired with the robot poses by order.
fn given_pose_views(
    robot_poses: &[RobotPose],
    args: &HandEyeArgs,
    path: &Path,
    options: &RobotPoseOptions,
) -> Result<Vec<HandEyeView>> {
    let target_poses = read_poses(path, options)?;
    if target_poses.len() != robot_poses.len() {
        bail!(
            "{} robot poses in {} but {} target poses in {}: one target pose per robot pose",
            robot_poses.len(),
            args.robot_poses.display(),
            target_poses.len(),
            path.display()
        );
    }
    let sigma_m = args.target_pose_sigma_mm / 1e3;
    let sigma_rad = args.target_pose_sigma_deg.to_radians();
    let covariance = Covariance6::from_diagonal(&nalgebra::Vector6::new(
        sigma_m * sigma_m,
        sigma_m * sigma_m,
        sigma_m * sigma_m,
        sigma_rad * sigma_rad,
        sigma_rad * sigma_rad,
        sigma_rad * sigma_rad,
    ));
    Ok(robot_poses
        .iter()
        .zip(&target_poses)
        .map(|(robot, target)| HandEyeView {
            name: robot.frame.clone(),
            base_from_flange: robot.base_from_flange,
            observation: TargetObservation::Pose(PoseWithCovariance::new(
                target.base_from_flange,
                covariance,
            )),
        })
        .collect())
}

/// Finds the target in one image: its points with their pixels.
enum TargetFinder {
    Rig {
        detector: Box<RigDetector>,
        target_index: usize,
        spec: rig::TargetSpec,
    },
    Chessboard(Chessboard),
}

impl TargetFinder {
    fn points(&self, name: &str, image: &Mat) -> Result<Option<Vec<PointObservation>>> {
        match self {
            TargetFinder::Chessboard(board) => Ok(board.view(name, image)?.map(|view| {
                view.corners
                    .iter()
                    .map(|corner| PointObservation {
                        point_in_target: corner.in_target,
                        pixel: corner.pixel,
                    })
                    .collect()
            })),
            TargetFinder::Rig {
                detector,
                target_index,
                spec,
            } => {
                let detections = detector
                    .detect(image)
                    .with_context(|| format!("detecting in {name}"))?;
                let result = &detections.targets[*target_index];
                if !matches!(result.outcome, TargetOutcome::Pose(_)) {
                    return Ok(None);
                }
                let points = detections.target_points(*target_index, spec);
                Ok((!points.is_empty()).then_some(points))
            }
        }
    }
}

fn finder(args: &HandEyeArgs) -> Result<(TargetFinder, CameraModel)> {
    if let Some(pattern) = &args.chessboard {
        let intrinsics_path = args
            .intrinsics
            .as_ref()
            .context("--chessboard needs --intrinsics")?;
        let intrinsics = rig::Intrinsics::load(intrinsics_path)?;
        let board = super::calibrate::chessboard(pattern, args.square)?;
        return Ok((TargetFinder::Chessboard(board), intrinsics.camera_model()));
    }
    let rig_path = args.rig.as_ref().context("--rig is required")?;
    let rig = rig::Rig::load(rig_path)?;
    let Some(target_index) = rig.targets.iter().position(|t| t.name == args.target) else {
        bail!("no target {:?}: {}", args.target, rig_path.display());
    };
    // Views of a calibration are few and precious: a board pose fitting its
    // corners to under 3 px is kept (its code check still refuses poses a
    // square off) and the refinement weighs and rejects views itself.
    let params = DetectorParams {
        lens: LensKnowledge::Approximate,
        polarity: args.polarity.into(),
        ..DetectorParams::default()
    };
    let detector = RigDetector::new(&rig, &args.camera, params)?;
    let camera = *detector.camera();
    Ok((
        TargetFinder::Rig {
            detector: Box::new(detector),
            target_index,
            spec: rig.targets[target_index].clone(),
        },
        camera,
    ))
}

/// Views from images, one per robot pose.
fn image_views(
    robot_poses: &[RobotPose],
    args: &HandEyeArgs,
    input: &Path,
) -> Result<(Vec<HandEyeView>, CameraModel)> {
    let (finder, camera) = finder(args)?;
    let mut images = Vec::new();
    let mut source = cameras::Source::open(input)?;
    while let Some(frame) = source.next_frame() {
        match frame {
            Ok(frame) => {
                let stem = Path::new(&frame.origin)
                    .file_stem()
                    .map_or(frame.origin.clone(), |s| s.to_string_lossy().into_owned());
                images.push((stem, frame.image));
            }
            Err(error) => bail!("{error}: every image must pair with its robot pose"),
        }
    }
    // Pair by name when every image has a pose of its name (extra poses
    // are the images not taken or not kept), else by order, one to one.
    let by_name = images
        .iter()
        .all(|(stem, _)| robot_poses.iter().any(|pose| &pose.frame == stem));
    if !by_name && images.len() != robot_poses.len() {
        bail!(
            "{} images in {} but {} robot poses in {}: one robot pose per image (or poses whose frame names the image)",
            images.len(),
            input.display(),
            robot_poses.len(),
            args.robot_poses.display()
        );
    }
    let mut views = Vec::new();
    for (index, (stem, image)) in images.iter().enumerate() {
        let pose = if by_name {
            robot_poses
                .iter()
                .find(|pose| &pose.frame == stem)
                .context("paired pose")?
        } else {
            &robot_poses[index]
        };
        match finder.points(stem, image)? {
            Some(points) => views.push(HandEyeView {
                name: stem.clone(),
                base_from_flange: pose.base_from_flange,
                observation: TargetObservation::Points(points),
            }),
            None => eprintln!("warning: {stem}: the target was not found; view left out"),
        }
    }
    if by_name && robot_poses.len() > images.len() {
        eprintln!(
            "warning: {} robot poses have no image of their name in {}",
            robot_poses.len() - images.len(),
            input.display()
        );
    }
    Ok((views, camera))
}

/// A pose as the contract's translation and xyzw rotation.
fn pose_json(pose: &geometry::Pose) -> serde_json::Value {
    let t = pose.translation.vector;
    serde_json::json!({
        "translation": [t.x, t.y, t.z],
        "rotation": geometry::quaternion_xyzw(&pose.rotation),
    })
}

fn write_outputs(result: &HandEyeResult, out: &Path) -> Result<()> {
    let mut json = result.to_contract_json();
    // Beyond the contract: every closed-form start, for comparison.
    let mounting = result.setup.mounting;
    json["closed_form"] = result
        .closed_form
        .iter()
        .map(|estimate| {
            serde_json::json!({
                "method": estimate.method.name(),
                "camera": {"parent": mounting.camera_parent(), "child": result.setup.camera,
                           "pose": pose_json(&estimate.parent_from_camera)},
                "target": {"parent": mounting.target_parent(), "child": result.setup.target,
                           "pose": pose_json(&estimate.parent_from_target)},
            })
        })
        .collect();
    if let Some(lens) = &result.refined_camera {
        json["refined_lens"] = serde_json::json!({
            "fx": lens.fx, "fy": lens.fy, "cx": lens.cx, "cy": lens.cy,
            "distortion": &lens.distortion()[..5],
        });
    }
    std::fs::write(out, serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("cannot write {}", out.display()))?;
    let yaml_path = out.with_extension("yaml");
    let mut yaml =
        String::from("# benchvision hand-eye result: parent_from_child, metres, quaternion xyzw\n");
    yaml.push_str(&format!("setup: {}\ntransforms:\n", json["setup"]));
    for transform in json["transforms"].as_array().into_iter().flatten() {
        let t = &transform["translation"];
        let q = &transform["rotation"];
        yaml.push_str(&format!(
            "  - parent: {}\n    child: {}\n    translation: {{x: {}, y: {}, z: {}}}\n    rotation: {{x: {}, y: {}, z: {}, w: {}}}\n",
            transform["parent"], transform["child"], t[0], t[1], t[2], q[0], q[1], q[2], q[3]
        ));
    }
    std::fs::write(&yaml_path, yaml)
        .with_context(|| format!("cannot write {}", yaml_path.display()))?;
    eprintln!("wrote {} and {}", out.display(), yaml_path.display());
    Ok(())
}
