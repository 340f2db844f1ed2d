//! The `hand-eye` preset: the written (noisy) robot poses compose with the
//! true hand-eye transforms to the true `camera_from_board` within the
//! noise, the board is whole in every view, relative rotations span two
//! axes (one with `single_axis`), and small rendered frames load.

use datasets::presets::hand_eye::{
    write_hand_eye_scene, HandEyeOptions, HandEyeRenderer, HandEyeSetup, HandEyeTruth,
};
use geometry::{rotation_error_rad, translation_error_m, unit_quaternion_from_xyzw, Pose};
use nalgebra::{Matrix3, SymmetricEigen, Translation3, Vector3};

const SETUPS: [HandEyeSetup; 2] = [HandEyeSetup::EyeInHand, HandEyeSetup::EyeToHand];

fn small(setup: HandEyeSetup, seed: u64) -> HandEyeOptions {
    HandEyeOptions {
        frames: 2,
        seed,
        setup,
        distortion: true,
        image_width: 480,
        image_height: 270,
        focal_px: (330.0, 370.0),
        ..HandEyeOptions::default()
    }
}

/// Largest composition errors a pose noise (σ_t, σ_r per axis) may cause:
/// translation errors of the flange plus its rotation error over ~1.5 m of
/// lever arm, 6σ of the 3-axis norm.
fn bounds(options: &HandEyeOptions) -> (f64, f64) {
    let sqrt3 = 3f64.sqrt();
    (
        6.0 * sqrt3 * (options.translation_noise_m + 1.5 * options.rotation_noise_rad),
        6.0 * sqrt3 * options.rotation_noise_rad,
    )
}

fn pose_from_json(value: &serde_json::Value) -> Pose {
    let numbers = |key: &str| -> Vec<f64> {
        value[key]
            .as_array()
            .expect("array")
            .iter()
            .map(|n| n.as_f64().expect("number"))
            .collect()
    };
    let t = numbers("translation");
    let q = numbers("rotation");
    Pose::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        unit_quaternion_from_xyzw([q[0], q[1], q[2], q[3]]).expect("quaternion"),
    )
}

fn read_csv(path: &std::path::Path) -> Vec<Pose> {
    let text = std::fs::read_to_string(path).expect("robot_poses.csv");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frame,x,y,z,qx,qy,qz,qw"));
    lines
        .enumerate()
        .map(|(index, line)| {
            let v: Vec<f64> = line
                .split(',')
                .map(|field| field.parse().expect("number"))
                .collect();
            assert_eq!(v.len(), 8);
            assert_eq!(v[0], index as f64);
            Pose::from_parts(
                Translation3::new(v[1], v[2], v[3]),
                unit_quaternion_from_xyzw([v[4], v[5], v[6], v[7]]).expect("quaternion"),
            )
        })
        .collect()
}

#[test]
fn written_scene_composes_to_the_true_views_and_frames_load() {
    for setup in SETUPS {
        let dir = tempfile::tempdir().expect("temp dir");
        let options = small(setup, 11);
        let summary = write_hand_eye_scene(dir.path(), &options).expect("render");
        assert_eq!(summary.frame_paths.len(), 2);
        for path in &summary.frame_paths {
            let image = image::open(path).expect("png").to_luma8();
            assert_eq!(image.dimensions(), (480, 270));
            let mean = image.pixels().map(|p| f64::from(p.0[0])).sum::<f64>() / (480.0 * 270.0);
            assert!((20.0..240.0).contains(&mean), "mean gray {mean}");
        }
        rig::Rig::load(&summary.rig_path).expect("rig.toml loads");
        let loaded = rig::Intrinsics::load(&summary.intrinsics_path).expect("cam.yaml");
        let renderer = HandEyeRenderer::new(&options).expect("renderer");
        assert!(
            (loaded.camera_matrix - renderer.camera().intrinsics().camera_matrix)
                .abs()
                .max()
                < 1e-6
        );

        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&summary.hand_eye_truth_path).expect("truth.json"),
        )
        .expect("json");
        let (camera_key, board_key) = match setup {
            HandEyeSetup::EyeInHand => ("flange_from_cam", "base_from_board"),
            HandEyeSetup::EyeToHand => ("base_from_cam", "flange_from_board"),
        };
        assert_eq!(json["setup"], setup.name());
        let truth = HandEyeTruth {
            setup,
            camera_transform: pose_from_json(&json[camera_key]),
            board_transform: pose_from_json(&json[board_key]),
        };
        assert!(
            translation_error_m(&truth.camera_transform, &renderer.truth().camera_transform)
                < 1e-12
        );
        assert_eq!(
            json["noise"]["translation_m"].as_f64(),
            Some(options.translation_noise_m)
        );
        assert_eq!(
            json["noise"]["rotation_rad"].as_f64(),
            Some(options.rotation_noise_rad)
        );
        let true_poses = json["base_from_flange_true"].as_array().expect("array");
        let measured = read_csv(&summary.robot_poses_path);
        assert_eq!((true_poses.len(), measured.len()), (2, 2));
        let (max_t, max_r) = bounds(&options);
        for (frame, (pose, true_json)) in measured.iter().zip(true_poses).enumerate() {
            let view = renderer.view(frame as u64).expect("view");
            let base_from_flange_true = pose_from_json(true_json);
            assert!(
                translation_error_m(&base_from_flange_true, &view.base_from_flange_true) < 1e-12
            );
            // The file's truth composes exactly, its robot pose within the noise.
            let exact = truth.camera_from_board(&base_from_flange_true);
            assert!(translation_error_m(&view.camera_from_board, &exact) < 1e-9);
            assert!(rotation_error_rad(&view.camera_from_board, &exact) < 1e-9);
            let noisy = truth.camera_from_board(pose);
            let (dt, dr) = (
                translation_error_m(&view.camera_from_board, &noisy),
                rotation_error_rad(&view.camera_from_board, &noisy),
            );
            assert!(
                dt < max_t && dr < max_r,
                "{setup:?} frame {frame}: {dt} m, {dr} rad"
            );
            assert!(dt > 0.0 && dr > 0.0, "the noise is applied");
        }
    }
}

/// Eigenvalues (descending) of Σ a aᵀ over the unit axes of the relative
/// rotations (≥ 2°) between every pair of views.
fn axis_spread(poses: &[Pose]) -> [f64; 3] {
    let mut scatter = Matrix3::zeros();
    let mut pairs = 0;
    for (i, a) in poses.iter().enumerate() {
        for b in &poses[i + 1..] {
            let relative = (a.inverse() * b).rotation;
            if relative.angle() < 2f64.to_radians() {
                continue;
            }
            let axis: Vector3<f64> = relative.scaled_axis().normalize();
            scatter += axis * axis.transpose();
            pairs += 1;
        }
    }
    assert!(pairs > 10, "{pairs} pairs rotate enough");
    let mut eigen: Vec<f64> = SymmetricEigen::new(scatter / f64::from(pairs))
        .eigenvalues
        .iter()
        .copied()
        .collect();
    eigen.sort_by(|a, b| b.total_cmp(a));
    [eigen[0], eigen[1], eigen[2]]
}

#[test]
fn views_keep_the_board_whole_and_spread_the_rotations() {
    for setup in SETUPS {
        for single_axis in [false, true] {
            let options = HandEyeOptions {
                setup,
                single_axis,
                seed: 7,
                distortion: true,
                ..HandEyeOptions::default()
            };
            let renderer = HandEyeRenderer::new(&options).expect("renderer");
            let camera = renderer.camera();
            let corners = renderer.calibration_renderer().corners();
            let (max_t, max_r) = bounds(&options);
            let mut flange_true = Vec::new();
            let mut flange_measured = Vec::new();
            let mut translation_noise = Vec::new();
            for frame in 0..u64::from(options.frames) {
                let view = renderer.view(frame).expect("view");
                for corner in &corners {
                    let pixel = camera
                        .project(&(view.camera_from_board * corner))
                        .expect("in front");
                    assert!(camera.contains(&pixel, 0.0), "frame {frame}: {pixel}");
                }
                let distance = (view.camera_from_board * nalgebra::Point3::new(0.135, 0.105, 0.0))
                    .coords
                    .norm();
                assert!((0.4..=0.7).contains(&distance), "distance {distance}");
                let noisy = renderer
                    .truth()
                    .camera_from_board(&view.base_from_flange_measured);
                assert!(translation_error_m(&view.camera_from_board, &noisy) < max_t);
                assert!(rotation_error_rad(&view.camera_from_board, &noisy) < max_r);
                translation_noise.extend(
                    (view.base_from_flange_measured.translation.vector
                        - view.base_from_flange_true.translation.vector)
                        .iter()
                        .copied(),
                );
                flange_true.push(view.base_from_flange_true);
                flange_measured.push(view.base_from_flange_measured);
            }
            // σ per axis as asked (60 samples: within ±40 %).
            let rms = (translation_noise.iter().map(|d| d * d).sum::<f64>()
                / translation_noise.len() as f64)
                .sqrt();
            assert!(
                (0.6..1.4).contains(&(rms / options.translation_noise_m)),
                "noise rms {rms}"
            );
            let spread = axis_spread(&flange_true);
            let measured_spread = axis_spread(&flange_measured);
            if single_axis {
                assert!(spread[1] < 1e-12, "{setup:?} single axis: {spread:?}");
                assert!(measured_spread[1] < 1e-3, "{measured_spread:?}");
            } else {
                assert!(spread[1] > 0.05, "{setup:?}: {spread:?}");
                assert!(measured_spread[1] > 0.05, "{measured_spread:?}");
            }
        }
    }
}

#[test]
fn the_same_seed_gives_the_same_robot_poses() {
    let options = small(HandEyeSetup::EyeToHand, 5);
    let a = HandEyeRenderer::new(&options).expect("renderer");
    let b = HandEyeRenderer::new(&options).expect("renderer");
    for frame in 0..5 {
        assert_eq!(a.view(frame).expect("a"), b.view(frame).expect("b"));
    }
    let other = HandEyeRenderer::new(&HandEyeOptions { seed: 6, ..options }).expect("renderer");
    assert_ne!(a.view(0).expect("a"), other.view(0).expect("other"));
}
