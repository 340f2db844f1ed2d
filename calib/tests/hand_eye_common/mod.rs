//! Synthetic hand-eye scenes for the tests: a 9×6 board of 30 mm squares
//! seen from 0.4–0.7 m by a distorted 1920×1080 camera, robot poses that put
//! it there, robot-pose and pixel noise; and the `../shared` data folder.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use calib::hand_eye::{HandEyeView, Mounting, TargetObservation};
use charuco::PointObservation;
use geometry::{perturb, CameraModel, Pose, Tangent6};
use nalgebra::{Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub const IMAGE_WIDTH_PX: f64 = 1920.0;
pub const IMAGE_HEIGHT_PX: f64 = 1080.0;
/// Corners kept this far inside the image.
const IMAGE_MARGIN_PX: f64 = 20.0;
pub const SQUARE_M: f64 = 0.03;
pub const CORNERS_X: usize = 9;
pub const CORNERS_Y: usize = 6;

/// Size, viewpoints and noise of a scene.
#[derive(Debug, Clone, Copy)]
pub struct SceneSpec {
    pub views: usize,
    pub pixel_sigma_px: f64,
    pub robot_translation_sigma_m: f64,
    pub robot_rotation_sigma_rad: f64,
    /// Range of the angle between the camera's line of sight and the board
    /// normal; viewpoints are spread uniformly over that band of the sphere.
    /// The default 20–60° follows hand-eye practice (large rotations between
    /// views, about many axes): with robot noise dominating, views near the
    /// normal add little about the camera's offset along its optical axis.
    pub min_tilt_rad: f64,
    pub max_tilt_rad: f64,
}

impl Default for SceneSpec {
    fn default() -> Self {
        SceneSpec {
            views: 20,
            pixel_sigma_px: 0.2,
            robot_translation_sigma_m: 1e-4,
            robot_rotation_sigma_rad: 0.01f64.to_radians(),
            min_tilt_rad: 20f64.to_radians(),
            max_tilt_rad: 60f64.to_radians(),
        }
    }
}

/// A scene with its truth.
pub struct Scene {
    pub mounting: Mounting,
    pub camera: CameraModel,
    /// `flange_from_camera` (eye-in-hand) or `base_from_camera` (eye-to-hand).
    pub true_parent_from_camera: Pose,
    /// `base_from_target` (eye-in-hand) or `flange_from_target` (eye-to-hand).
    pub true_parent_from_target: Pose,
    pub true_camera_from_target: Vec<Pose>,
    /// Views with noisy robot poses and noisy corner pixels.
    pub views: Vec<HandEyeView>,
}

pub fn camera_model() -> CameraModel {
    CameraModel::new(
        1400.0,
        1398.0,
        962.0,
        538.0,
        &[-0.08, 0.02, 2e-4, -1e-4, 0.0],
    )
}

pub fn board_points() -> Vec<Point3<f64>> {
    (0..CORNERS_Y)
        .flat_map(|row| {
            (0..CORNERS_X).map(move |column| {
                Point3::new(column as f64 * SQUARE_M, row as f64 * SQUARE_M, 0.0)
            })
        })
        .collect()
}

pub fn pose(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Pose {
    Pose::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// The true transforms of each setup: a camera a few centimetres off the
/// flange and a board on the table, or a camera above the cell and a board
/// on the flange.
pub fn true_transforms(mounting: Mounting) -> (Pose, Pose) {
    match mounting {
        Mounting::EyeInHand => (
            pose(0.04, -0.06, 0.11, 0.1, -0.15, 1.2),
            pose(0.75, 0.15, 0.02, 0.02, -0.01, 0.7),
        ),
        Mounting::EyeToHand => (
            pose(1.1, -0.3, 0.9, 2.5, 0.2, 1.9),
            pose(0.02, -0.03, 0.09, 0.05, 3.1, 0.3),
        ),
    }
}

/// A camera 0.4–0.7 m from the board centre, tilted within the spec's band
/// off its normal, looking near the centre, rolled anywhere, seeing every
/// corner.
fn random_camera_from_target(rng: &mut ChaCha8Rng, camera: &CameraModel, spec: &SceneSpec) -> Pose {
    let points = board_points();
    let centre = Vector3::new(
        (CORNERS_X - 1) as f64 * SQUARE_M / 2.0,
        (CORNERS_Y - 1) as f64 * SQUARE_M / 2.0,
        0.0,
    );
    loop {
        let distance = rng.gen_range(0.4..0.7);
        let tilt = rng
            .gen_range(spec.max_tilt_rad.cos()..=spec.min_tilt_rad.cos())
            .acos();
        let heading = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        // OpenCV's board frame has z into the board: the camera is on the
        // −z side, so that camera_from_target has the target in front.
        let direction = Vector3::new(
            tilt.sin() * heading.cos(),
            tilt.sin() * heading.sin(),
            -tilt.cos(),
        );
        let camera_centre = centre + direction * distance;
        let look_at =
            centre + Vector3::new(rng.gen_range(-0.03..0.03), rng.gen_range(-0.03..0.03), 0.0);
        let forward = (look_at - camera_centre).normalize();
        let helper = if forward.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let right0 = forward.cross(&helper).normalize();
        let roll = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
        let right =
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(forward), roll) * right0;
        let down = forward.cross(&right);
        let rotation = Rotation3::from_basis_unchecked(&[right, down, forward]);
        let target_from_camera = Pose::from_parts(
            Translation3::from(camera_centre),
            UnitQuaternion::from_rotation_matrix(&rotation),
        );
        let camera_from_target = target_from_camera.inverse();
        let visible = points.iter().all(|point| {
            camera
                .project(&(camera_from_target * point))
                .is_some_and(|pixel| {
                    pixel.x > IMAGE_MARGIN_PX
                        && pixel.x < IMAGE_WIDTH_PX - IMAGE_MARGIN_PX
                        && pixel.y > IMAGE_MARGIN_PX
                        && pixel.y < IMAGE_HEIGHT_PX - IMAGE_MARGIN_PX
                })
        });
        if visible {
            return camera_from_target;
        }
    }
}

/// The robot pose that puts camera and target in `camera_from_target`.
pub fn true_base_from_flange(
    mounting: Mounting,
    parent_from_camera: &Pose,
    parent_from_target: &Pose,
    camera_from_target: &Pose,
) -> Pose {
    match mounting {
        // camera_from_target = X⁻¹ · base_from_flange⁻¹ · Y.
        Mounting::EyeInHand => {
            parent_from_target * camera_from_target.inverse() * parent_from_camera.inverse()
        }
        // camera_from_target = X⁻¹ · base_from_flange · Y.
        Mounting::EyeToHand => {
            parent_from_camera * camera_from_target * parent_from_target.inverse()
        }
    }
}

pub fn gaussian_tangent(
    rng: &mut ChaCha8Rng,
    translation_sigma: f64,
    rotation_sigma: f64,
) -> Tangent6 {
    let t = Normal::new(0.0, translation_sigma).expect("σ");
    let r = Normal::new(0.0, rotation_sigma).expect("σ");
    Tangent6::new(
        t.sample(rng),
        t.sample(rng),
        t.sample(rng),
        r.sample(rng),
        r.sample(rng),
        r.sample(rng),
    )
}

/// A seeded scene with pixel observations.
pub fn synthetic_scene(mounting: Mounting, seed: u64, spec: SceneSpec) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let camera = camera_model();
    let (x, y) = true_transforms(mounting);
    let pixel_noise = Normal::new(0.0, spec.pixel_sigma_px).expect("σ");
    let points = board_points();
    let mut views = Vec::new();
    let mut true_camera_from_target = Vec::new();
    for index in 0..spec.views {
        let camera_from_target = random_camera_from_target(&mut rng, &camera, &spec);
        let truth = true_base_from_flange(mounting, &x, &y, &camera_from_target);
        let reported = perturb(
            &truth,
            &gaussian_tangent(
                &mut rng,
                spec.robot_translation_sigma_m,
                spec.robot_rotation_sigma_rad,
            ),
        );
        let observations = points
            .iter()
            .map(|point| {
                let pixel = camera
                    .project(&(camera_from_target * point))
                    .expect("visible by construction");
                PointObservation {
                    point_in_target: *point,
                    pixel: Point2::new(
                        pixel.x + pixel_noise.sample(&mut rng),
                        pixel.y + pixel_noise.sample(&mut rng),
                    ),
                }
            })
            .collect();
        views.push(HandEyeView {
            name: format!("{index:02}.png"),
            base_from_flange: reported,
            observation: TargetObservation::Points(observations),
        });
        true_camera_from_target.push(camera_from_target);
    }
    Scene {
        mounting,
        camera,
        true_parent_from_camera: x,
        true_parent_from_target: y,
        true_camera_from_target,
        views,
    }
}

/// `../shared/<relative>` beside the workspace, or `None` after printing
/// `SKIPPED: …` (a fresh clone has no `../shared`).
pub fn shared_folder(relative: &str) -> Option<PathBuf> {
    let folder = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared")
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
