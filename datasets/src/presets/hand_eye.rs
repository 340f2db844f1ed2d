//! The hand-eye scene: the calibration preset's ChArUco board (`board`) seen
//! by the camera `cam` while a robot moves, with the robot's reported poses
//! (`base_from_flange`, noisy as a real robot's) and the true hand-eye
//! transforms, so a hand-eye calibration can be scored against them.
//!
//! # Frames (the contract's names)
//! `base` (the robot base, z up, the table at z = 0), `flange` (the tool
//! flange, whose pose the robot reports), `cam` (OpenCV camera frame) and
//! `board` (its ChArUco frame, +z into the board).
//! - **Eye-in-hand**: the camera rides on the flange. Fixed truth:
//!   `flange_from_cam` (≈ 10 cm offset, a few degrees) and `base_from_board`
//!   (the board face up on the table, its centre 0.5 m in front of the base).
//!   Per view: `base_from_flange = base_from_board · board_from_cam ·
//!   cam_from_flange`.
//! - **Eye-to-hand**: the camera stands still, the gripper holds the board.
//!   Fixed truth: `base_from_cam` (1.2 m in front of the base, 0.75 m up,
//!   looking back and down at the workspace) and `flange_from_board` (the
//!   board's face along the flange's z, its centre 5 cm out). Per view:
//!   `base_from_flange = base_from_cam · cam_from_board · board_from_flange`.
//!
//! # Views
//! Per frame a `camera_from_board` is drawn: the board centre on the ray of
//! a pixel in the middle 30 % of the image (each axis), 0.4–0.7 m from the
//! camera centre, the board tilted from facing the camera by up to 50° about
//! a random axis in the image plane, then rolled by up to ±90° about its
//! normal (wide tilts and rolls: larger motions between views pin the
//! hand-eye translation down; with ±30° the robot-pose noise alone leaves
//! it ~0.1 mm off). A view is kept when every inner chessboard corner projects into
//! the image (2 px margin); otherwise it is drawn again. With `single_axis`
//! the tilt is drawn once per sequence and only the roll changes, so every
//! relative rotation between two views (of the camera, and so of the
//! flange) is about one and the same axis: the degenerate case a hand-eye
//! calibration must refuse.
//!
//! # Noise
//! The reported pose is the true one perturbed as [`geometry::perturb`]
//! does: `t + δt`, `exp(δθ) R`, every component of `δt` and `δθ` drawn from
//! N(0, σ) (σ = 0.1 mm and 0.01° by default).
//!
//! # Files
//! `frames/000000.png …`, `rig.toml` (camera `cam` → `cam.yaml`, target
//! `board`), `cam.yaml` (the TRUE intrinsics), `truth.jsonl` (`board_from_cam`
//! per frame, as the calibration preset), `robot_poses.csv`
//! (`frame,x,y,z,qx,qy,qz,qw`: metres, quaternion xyzw, the NOISY
//! `base_from_flange`) and `truth.json` (the true transforms, the noise and
//! the true `base_from_flange` per frame).
//!
//! # Randomness
//! Intrinsics once per sequence; the view, then the robot noise, then ink,
//! lighting and blur per frame, from the frame's scene stream; sensor noise
//! from the frame's own stream (as in the calibration preset).

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use geometry::{perturb, quaternion_xyzw, Pose, Tangent6};
use nalgebra::{Point2, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rig::CharucoLayout;

use crate::presets::calibration::{
    calibration_board, CalibrationFrame, CalibrationOptions, CalibrationPlacement,
    CalibrationRenderer, CALIBRATION_BOARD, CALIBRATION_CAMERA,
};
use crate::presets::sequence_writer::SequenceWriter;
use crate::seeding::{stream, uniform, Purpose};
use crate::{CameraModel, DatasetError};

/// The robot's base frame.
pub const BASE_FRAME: &str = "base";
/// The robot's flange frame.
pub const FLANGE_FRAME: &str = "flange";
/// View draws per frame before giving up.
const MAX_ATTEMPTS: u32 = 100_000;
/// The board centre's pixel is drawn in this middle fraction of each axis.
const CENTRE_SPREAD: f64 = 0.3;
/// The scene stream of the draws made once per sequence (beyond any frame).
const SEQUENCE_STREAM: u64 = (1 << 56) - 1;

/// Where the camera is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HandEyeSetup {
    /// On the flange, looking at a board fixed on the table.
    EyeInHand,
    /// Fixed, looking at a board held by the gripper.
    EyeToHand,
}

impl HandEyeSetup {
    /// The contract's name: `eye-in-hand` or `eye-to-hand`.
    pub fn name(self) -> &'static str {
        match self {
            HandEyeSetup::EyeInHand => "eye-in-hand",
            HandEyeSetup::EyeToHand => "eye-to-hand",
        }
    }
}

/// Options of the hand-eye scene.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeOptions {
    /// Frames (robot poses) to write.
    pub frames: u32,
    /// The seed of everything random.
    pub seed: u64,
    /// Eye-in-hand or eye-to-hand.
    pub setup: HandEyeSetup,
    /// A realistic random lens distortion (as the calibration preset's).
    pub distortion: bool,
    /// The layout of the calibration preset's 9 × 7 board.
    pub layout: CharucoLayout,
    /// Range of the distance from the camera centre to the board centre, m.
    pub distance_m: (f64, f64),
    /// Largest tilt of the board from facing the camera, degrees.
    pub max_tilt_deg: f64,
    /// Largest roll of the board about its normal, ± degrees.
    pub max_roll_deg: f64,
    /// Every relative rotation about one axis (the tilt fixed, only the
    /// roll changing): the degenerate case.
    pub single_axis: bool,
    /// σ of each translation component of the robot's pose noise, m.
    pub translation_noise_m: f64,
    /// σ of each rotation component of the robot's pose noise, radians.
    pub rotation_noise_rad: f64,
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// Range of the focal length (fx = fy), pixels.
    pub focal_px: (f64, f64),
    /// The Gaussian PSF's σ in pixels; `None` draws it per frame.
    pub psf_sigma_px: Option<f64>,
    /// Read and shot noise.
    pub sensor_noise: bool,
}

impl Default for HandEyeOptions {
    fn default() -> Self {
        let calibration = CalibrationOptions::default();
        HandEyeOptions {
            frames: 20,
            seed: 0,
            setup: HandEyeSetup::EyeInHand,
            distortion: false,
            layout: CharucoLayout::Legacy,
            distance_m: (0.4, 0.7),
            max_tilt_deg: 50.0,
            max_roll_deg: 90.0,
            single_axis: false,
            translation_noise_m: 1e-4,
            rotation_noise_rad: 0.01f64.to_radians(),
            image_width: calibration.image_width,
            image_height: calibration.image_height,
            focal_px: calibration.focal_px,
            psf_sigma_px: calibration.psf_sigma_px,
            sensor_noise: calibration.sensor_noise,
        }
    }
}

impl HandEyeOptions {
    /// The calibration preset's options that render these views.
    pub fn calibration_options(&self) -> CalibrationOptions {
        CalibrationOptions {
            frames: self.frames,
            seed: self.seed,
            distortion: self.distortion,
            image_width: self.image_width,
            image_height: self.image_height,
            focal_px: self.focal_px,
            board: calibration_board(self.layout),
            distance_m: self.distance_m,
            max_tilt_deg: self.max_tilt_deg,
            max_roll_deg: self.max_roll_deg,
            psf_sigma_px: self.psf_sigma_px,
            sensor_noise: self.sensor_noise,
            ..CalibrationOptions::default()
        }
    }
}

/// The fixed true transforms of a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeTruth {
    /// The setup.
    pub setup: HandEyeSetup,
    /// Eye-in-hand: `flange_from_cam`; eye-to-hand: `base_from_cam`.
    pub camera_transform: Pose,
    /// Eye-in-hand: `base_from_board`; eye-to-hand: `flange_from_board`.
    pub board_transform: Pose,
}

impl HandEyeTruth {
    /// The fixed transforms of `setup` for a board whose centre is
    /// `board_centre` (board frame).
    fn of(setup: HandEyeSetup, board_centre: &Point3<f64>) -> HandEyeTruth {
        let face_down = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
        let centred = |rotation: UnitQuaternion<f64>, centre_in_parent: Vector3<f64>| {
            Pose::from_parts(
                Translation3::from(centre_in_parent - rotation * board_centre.coords),
                rotation,
            )
        };
        match setup {
            HandEyeSetup::EyeInHand => HandEyeTruth {
                setup,
                camera_transform: Pose::from_parts(
                    Translation3::new(0.04, -0.085, 0.045),
                    UnitQuaternion::from_euler_angles(0.035, -0.05, 0.06),
                ),
                // Face up on the table (its +z, into the board, is down),
                // turned 4° about the vertical.
                board_transform: centred(
                    face_down * UnitQuaternion::from_euler_angles(0.0, 0.0, 0.07),
                    Vector3::new(0.5, 0.05, 0.0),
                ),
            },
            HandEyeSetup::EyeToHand => {
                let eye = Vector3::new(1.2, 0.1, 0.75);
                let look_at = Vector3::new(0.55, 0.0, 0.3);
                // z along the line of sight, y (image down) towards −z of
                // the base, x to the right.
                let rotation = UnitQuaternion::face_towards(&(look_at - eye), &-Vector3::z());
                HandEyeTruth {
                    setup,
                    camera_transform: Pose::from_parts(Translation3::from(eye), rotation),
                    // The printed face looks along the flange's +z.
                    board_transform: centred(
                        face_down * UnitQuaternion::from_euler_angles(0.05, -0.035, 0.09),
                        Vector3::new(0.01, -0.01, 0.05),
                    ),
                }
            }
        }
    }

    /// The true `base_from_flange` of a view.
    pub fn base_from_flange(&self, camera_from_board: &Pose) -> Pose {
        match self.setup {
            HandEyeSetup::EyeInHand => {
                self.board_transform * camera_from_board.inverse() * self.camera_transform.inverse()
            }
            HandEyeSetup::EyeToHand => {
                self.camera_transform * camera_from_board * self.board_transform.inverse()
            }
        }
    }

    /// The `camera_from_board` that a robot pose and these transforms
    /// imply (the inverse of [`HandEyeTruth::base_from_flange`]).
    pub fn camera_from_board(&self, base_from_flange: &Pose) -> Pose {
        match self.setup {
            HandEyeSetup::EyeInHand => {
                self.camera_transform.inverse() * base_from_flange.inverse() * self.board_transform
            }
            HandEyeSetup::EyeToHand => {
                self.camera_transform.inverse() * base_from_flange * self.board_transform
            }
        }
    }

    /// The names of the two transforms: `(camera's, board's)`.
    pub fn names(&self) -> (String, String) {
        let (camera_parent, board_parent) = match self.setup {
            HandEyeSetup::EyeInHand => (FLANGE_FRAME, BASE_FRAME),
            HandEyeSetup::EyeToHand => (BASE_FRAME, FLANGE_FRAME),
        };
        (
            format!("{camera_parent}_from_{CALIBRATION_CAMERA}"),
            format!("{board_parent}_from_{CALIBRATION_BOARD}"),
        )
    }
}

/// One robot pose and what the camera sees from it.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeView {
    /// `cam_from_board`, exact.
    pub camera_from_board: Pose,
    /// The true `base_from_flange`.
    pub base_from_flange_true: Pose,
    /// The reported `base_from_flange` (with the noise).
    pub base_from_flange_measured: Pose,
}

/// A rendered frame with its view.
#[derive(Debug, Clone)]
pub struct HandEyeFrame {
    /// The robot pose and the camera's view.
    pub view: HandEyeView,
    /// The image and its truth, rendered as the calibration preset does.
    pub rendered: CalibrationFrame,
}

/// What [`write_hand_eye_scene`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeSummary {
    /// `out_dir/rig.toml`.
    pub rig_path: PathBuf,
    /// `out_dir/cam.yaml` (the true intrinsics).
    pub intrinsics_path: PathBuf,
    /// `out_dir/truth.jsonl` (`board_from_cam` per frame).
    pub truth_path: PathBuf,
    /// `out_dir/robot_poses.csv` (the noisy `base_from_flange`).
    pub robot_poses_path: PathBuf,
    /// `out_dir/truth.json` (the true hand-eye transforms).
    pub hand_eye_truth_path: PathBuf,
    /// `out_dir/frames/000000.png`, ….
    pub frame_paths: Vec<PathBuf>,
}

/// A hand-eye sequence, ready to draw or render any frame.
#[derive(Debug, Clone)]
pub struct HandEyeRenderer {
    options: HandEyeOptions,
    renderer: CalibrationRenderer,
    truth: HandEyeTruth,
    /// With `single_axis`: the one tilt of every view.
    fixed_tilt: UnitQuaternion<f64>,
}

impl HandEyeRenderer {
    /// Checks the options, draws the intrinsics and prepares the renderer.
    pub fn new(options: &HandEyeOptions) -> Result<HandEyeRenderer, DatasetError> {
        for (name, sigma) in [
            ("translation_noise_m", options.translation_noise_m),
            ("rotation_noise_rad", options.rotation_noise_rad),
        ] {
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(DatasetError::invalid(name, format!("{sigma} (σ ≥ 0)")));
            }
        }
        let renderer = CalibrationRenderer::new(&options.calibration_options())?;
        let truth = HandEyeTruth::of(options.setup, &board_centre(&renderer));
        let mut rng = stream(options.seed, Purpose::Scene, SEQUENCE_STREAM);
        let half = (0.5 * options.max_tilt_deg).to_radians();
        let fixed_tilt = tilt(&mut rng, (half, half));
        Ok(HandEyeRenderer {
            options: options.clone(),
            renderer,
            truth,
            fixed_tilt,
        })
    }

    /// The options.
    pub fn options(&self) -> &HandEyeOptions {
        &self.options
    }

    /// The fixed true transforms.
    pub fn truth(&self) -> &HandEyeTruth {
        &self.truth
    }

    /// The camera model (true intrinsics).
    pub fn camera(&self) -> &CameraModel {
        self.renderer.camera()
    }

    /// The renderer of the board's views (rig file, intrinsics, corners).
    pub fn calibration_renderer(&self) -> &CalibrationRenderer {
        &self.renderer
    }

    /// The robot pose and view of frame `frame` (see the module
    /// documentation).
    pub fn view(&self, frame: u64) -> Result<HandEyeView, DatasetError> {
        self.draw_view(&mut stream(self.options.seed, Purpose::Scene, frame))
            .map(|(view, _)| view)
    }

    fn draw_view(
        &self,
        rng: &mut ChaCha8Rng,
    ) -> Result<(HandEyeView, CalibrationPlacement), DatasetError> {
        let options = &self.options;
        let camera = self.renderer.camera();
        let centre = board_centre(&self.renderer);
        let corners = self.renderer.corners();
        let (width, height) = (
            f64::from(options.image_width),
            f64::from(options.image_height),
        );
        let spread = |size: f64, rng: &mut ChaCha8Rng| {
            size * (0.5 + CENTRE_SPREAD * rng.gen_range(-0.5..=0.5)) - 0.5
        };
        for _ in 0..MAX_ATTEMPTS {
            let pixel = Point2::new(spread(width, rng), spread(height, rng));
            let distance = uniform(rng, options.distance_m);
            let drawn_tilt = tilt(rng, (0.0, options.max_tilt_deg.to_radians()));
            let roll = rng
                .gen_range(-options.max_roll_deg..=options.max_roll_deg)
                .to_radians();
            let Some(ray) = camera.unproject(pixel) else {
                continue;
            };
            let tilt_rotation = if options.single_axis {
                self.fixed_tilt
            } else {
                drawn_tilt
            };
            let rotation =
                tilt_rotation * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
            let translation = ray.normalize() * distance - rotation * centre.coords;
            let camera_from_board = Pose::from_parts(Translation3::from(translation), rotation);
            let inside = corners.iter().all(|corner| {
                camera
                    .project(&(camera_from_board * corner))
                    .is_some_and(|pixel| camera.contains(&pixel, 2.0))
            });
            if !inside {
                continue;
            }
            let base_from_flange_true = self.truth.base_from_flange(&camera_from_board);
            let mut noise = Tangent6::zeros();
            for (index, value) in noise.iter_mut().enumerate() {
                let sigma = if index < 3 {
                    options.translation_noise_m
                } else {
                    options.rotation_noise_rad
                };
                let normal: f64 = StandardNormal.sample(rng);
                *value = sigma * normal;
            }
            let view = HandEyeView {
                camera_from_board,
                base_from_flange_measured: perturb(&base_from_flange_true, &noise),
                base_from_flange_true,
            };
            let placement = CalibrationPlacement {
                board_from_camera: camera_from_board.inverse(),
                centre_pixel: pixel,
                tilt_deg: (rotation * Vector3::z())
                    .z
                    .clamp(-1.0, 1.0)
                    .acos()
                    .to_degrees(),
            };
            return Ok((view, placement));
        }
        Err(DatasetError::invalid(
            "view",
            "no view keeps the board's corners in the image: a longer distance, \
             a smaller tilt and roll or a shorter focal length",
        ))
    }

    /// Draws and renders frame `frame`.
    pub fn render_frame(&self, frame: u64) -> Result<HandEyeFrame, DatasetError> {
        let mut rng = stream(self.options.seed, Purpose::Scene, frame);
        let (view, placement) = self.draw_view(&mut rng)?;
        let rendered = self.renderer.render_placement(&mut rng, frame, placement)?;
        Ok(HandEyeFrame { view, rendered })
    }

    /// The `truth.json` of a sequence whose true robot poses are
    /// `base_from_flange_true` (frame by frame).
    pub fn truth_json(&self, base_from_flange_true: &[Pose]) -> serde_json::Value {
        let (camera_name, board_name) = self.truth.names();
        let mut value = serde_json::json!({
            "setup": self.options.setup.name(),
            "noise": {
                "translation_m": self.options.translation_noise_m,
                "rotation_rad": self.options.rotation_noise_rad,
            },
            "base_from_flange_true": base_from_flange_true
                .iter()
                .enumerate()
                .map(|(frame, pose)| {
                    let mut entry = pose_json(pose);
                    entry["frame"] = frame.into();
                    entry
                })
                .collect::<Vec<_>>(),
        });
        value[camera_name] = pose_json(&self.truth.camera_transform);
        value[board_name] = pose_json(&self.truth.board_transform);
        value
    }
}

/// Writes a sequence (see the module documentation for the files).
pub fn write_hand_eye_scene(
    out_dir: &Path,
    options: &HandEyeOptions,
) -> Result<HandEyeSummary, DatasetError> {
    let renderer = HandEyeRenderer::new(options)?;
    let mut sequence = SequenceWriter::create(out_dir, "truth.jsonl")?;
    let rig_path = out_dir.join("rig.toml");
    renderer.renderer.rig_file()?.write(&rig_path)?;
    let intrinsics_path = out_dir.join(format!("{CALIBRATION_CAMERA}.yaml"));
    renderer
        .renderer
        .intrinsics()
        .write_opencv_yaml(&intrinsics_path)?;
    let mut csv = String::from("frame,x,y,z,qx,qy,qz,qw\n");
    let mut true_poses = Vec::new();
    for frame in 0..u64::from(options.frames) {
        let HandEyeFrame { view, rendered } = renderer.render_frame(frame)?;
        sequence.write_json(frame, &rendered.image, &rendered.truth)?;
        let pose = &view.base_from_flange_measured;
        let t = pose.translation.vector;
        let [qx, qy, qz, qw] = quaternion_xyzw(&pose.rotation);
        csv.push_str(&format!(
            "{frame},{},{},{},{qx},{qy},{qz},{qw}\n",
            t.x, t.y, t.z
        ));
        true_poses.push(view.base_from_flange_true);
    }
    let (truth_path, frame_paths) = sequence.finish()?;
    let robot_poses_path = out_dir.join("robot_poses.csv");
    write_file(&robot_poses_path, &csv)?;
    let hand_eye_truth_path = out_dir.join("truth.json");
    let json = renderer.truth_json(&true_poses);
    let text = serde_json::to_string_pretty(&json).map_err(|source| DatasetError::Json {
        frame: 0,
        path: hand_eye_truth_path.clone(),
        source,
    })?;
    write_file(&hand_eye_truth_path, &(text + "\n"))?;
    Ok(HandEyeSummary {
        rig_path,
        intrinsics_path,
        truth_path,
        robot_poses_path,
        hand_eye_truth_path,
        frame_paths,
    })
}

/// The centre of the board's pattern, board frame.
fn board_centre(renderer: &CalibrationRenderer) -> Point3<f64> {
    let board = &renderer.options().board;
    Point3::new(
        f64::from(board.squares_x) * board.square_length_m / 2.0,
        f64::from(board.squares_y) * board.square_length_m / 2.0,
        0.0,
    )
}

/// A tilt by an angle drawn uniformly in `range` (radians) about a random
/// axis in the image plane.
fn tilt(rng: &mut ChaCha8Rng, range: (f64, f64)) -> UnitQuaternion<f64> {
    let angle = uniform(rng, range);
    let azimuth = rng.gen_range(0.0..2.0 * PI);
    UnitQuaternion::from_axis_angle(
        &Unit::new_normalize(Vector3::new(azimuth.cos(), azimuth.sin(), 0.0)),
        angle,
    )
}

/// A pose object of the contract: translation (m) and rotation (xyzw).
fn pose_json(pose: &Pose) -> serde_json::Value {
    let t = pose.translation.vector;
    serde_json::json!({
        "translation": [t.x, t.y, t.z],
        "rotation": quaternion_xyzw(&pose.rotation),
    })
}

fn write_file(path: &Path, text: &str) -> Result<(), DatasetError> {
    std::fs::write(path, text).map_err(|source| DatasetError::Write {
        path: path.to_path_buf(),
        source,
    })
}
