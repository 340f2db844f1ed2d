//! Hand-eye calibrations that must fail, and say why: rotations about one
//! axis, mixed-up conventions, too few views, robot-pose files in the wrong
//! unit or with a NaN.

mod hand_eye_common;

use calib::hand_eye::{
    calibrate_hand_eye, read_robot_poses, HandEyeError, HandEyeOptions, HandEyeSetup, HandEyeView,
    LengthUnit, Location, Mounting, QuaternionOrder, RobotPoseOptions, RobotPoseProblem,
    RotationConvention, TargetObservation,
};
use calib::CalibError;
use geometry::{perturb, Covariance6, PoseWithCovariance};
use hand_eye_common::{
    gaussian_tangent, pose, synthetic_scene, true_base_from_flange, true_transforms, SceneSpec,
};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn calibrate(
    mounting: Mounting,
    views: &[HandEyeView],
    camera: Option<&geometry::CameraModel>,
) -> Result<calib::hand_eye::HandEyeResult, CalibError> {
    calibrate_hand_eye(
        &HandEyeSetup::new(mounting, "front", "board"),
        views,
        camera,
        &HandEyeOptions::default(),
    )
}

/// A target-pose covariance of a board at half a metre: 0.2 mm across,
/// 0.6 mm in depth, 0.02° about every axis.
fn target_pose_covariance() -> Covariance6 {
    let rotation = 0.02f64.to_radians().powi(2);
    Covariance6::from_diagonal(&nalgebra::Vector6::new(
        4e-8, 4e-8, 3.6e-7, rotation, rotation, rotation,
    ))
}

#[test]
fn rotations_about_one_flange_axis_are_refused_naming_the_axis() {
    let mounting = Mounting::EyeInHand;
    let (x, y) = true_transforms(mounting);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    // A SCARA-like robot: the flange only ever turns about its own z axis.
    let start = true_base_from_flange(
        mounting,
        &x,
        &y,
        &pose(-0.1, 0.05, 0.5, 3.1, 0.0, 0.4).inverse(),
    );
    let views: Vec<HandEyeView> = [0.0f64, 25.0, 50.0, -30.0, -60.0, 80.0]
        .iter()
        .enumerate()
        .map(|(index, degrees)| {
            let turn = Translation3::new(0.03 * index as f64, -0.02 * index as f64, 0.0)
                * nalgebra::Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), degrees.to_radians()),
                );
            let truth = start * turn;
            let camera_from_target = x.inverse() * truth.inverse() * y;
            HandEyeView {
                name: format!("{index}"),
                base_from_flange: perturb(&truth, &gaussian_tangent(&mut rng, 1e-4, 1.7e-4)),
                observation: TargetObservation::Pose(PoseWithCovariance::new(
                    camera_from_target,
                    target_pose_covariance(),
                )),
            }
        })
        .collect();
    let error = calibrate(mounting, &views, None).expect_err("refused");
    let message = error.to_string();
    eprintln!("{message}");
    assert!(
        matches!(
            error,
            CalibError::HandEye(HandEyeError::SingleRotationAxis { axis, .. }) if axis[2] > 0.999
        ),
        "{message}"
    );
    assert!(message.contains("flange (≈ z) axis"), "{message}");
    assert!(
        message.contains("translation of flange_from_camera along that axis cannot be determined"),
        "{message}"
    );
}

#[test]
fn inverted_robot_poses_are_named_with_the_spread_before_and_after() {
    for mounting in [Mounting::EyeInHand, Mounting::EyeToHand] {
        let mut scene = synthetic_scene(mounting, 5, SceneSpec::default());
        for view in &mut scene.views {
            view.base_from_flange = view.base_from_flange.inverse();
        }
        let error = calibrate(mounting, &scene.views, Some(&scene.camera)).expect_err("refused");
        let message = error.to_string();
        eprintln!("{mounting:?}: {message}");
        assert!(
            matches!(
                error,
                CalibError::HandEye(HandEyeError::ConventionMismatch { .. })
            ),
            "{message}"
        );
        assert!(
            message.starts_with("robot poses look like flange_from_base, not base_from_flange: inverted, the spread of"),
            "{message}"
        );
    }
}

#[test]
fn inverted_target_poses_and_a_swapped_setup_are_named() {
    let scene = synthetic_scene(Mounting::EyeInHand, 6, SceneSpec::default());
    let inverted_targets: Vec<HandEyeView> = scene
        .views
        .iter()
        .zip(&scene.true_camera_from_target)
        .map(|(view, truth)| HandEyeView {
            observation: TargetObservation::Pose(PoseWithCovariance::new(
                truth.inverse(),
                target_pose_covariance(),
            )),
            ..view.clone()
        })
        .collect();
    let message = calibrate(Mounting::EyeInHand, &inverted_targets, None)
        .expect_err("refused")
        .to_string();
    eprintln!("{message}");
    assert!(
        message.starts_with("target poses look like target_from_camera, not camera_from_target"),
        "{message}"
    );

    let eye_to_hand = synthetic_scene(Mounting::EyeToHand, 7, SceneSpec::default());
    let message = calibrate(
        Mounting::EyeInHand,
        &eye_to_hand.views,
        Some(&eye_to_hand.camera),
    )
    .expect_err("refused")
    .to_string();
    eprintln!("{message}");
    assert!(
        message.starts_with("the setup looks like eye-to-hand, not eye-in-hand"),
        "{message}"
    );
}

#[test]
fn too_few_views_and_points_without_a_camera_are_refused() {
    let scene = synthetic_scene(Mounting::EyeInHand, 8, SceneSpec::default());
    assert!(matches!(
        calibrate(Mounting::EyeInHand, &scene.views[..2], Some(&scene.camera)),
        Err(CalibError::TooFewViews {
            found: 2,
            needed: 3,
            ..
        })
    ));
    assert!(matches!(
        calibrate(Mounting::EyeInHand, &scene.views, None),
        Err(CalibError::HandEye(HandEyeError::NoCameraModel { .. }))
    ));
}

#[test]
fn robot_poses_in_millimetres_declared_as_metres_are_refused() {
    let folder = std::env::temp_dir().join(format!("calib-hand-eye-{}", std::process::id()));
    std::fs::create_dir_all(&folder).expect("temp folder");
    let path = folder.join("robot_poses.csv");
    std::fs::write(
        &path,
        "frame,x,y,z,qx,qy,qz,qw\n00.png,412.5,-80.25,633.0,0,0,0,1\n01.png,398.0,-12.5,640.1,0,0.0998334,0,0.9950042\n",
    )
    .expect("written");
    let quaternion = RotationConvention::Quaternion(QuaternionOrder::Xyzw);
    let error = read_robot_poses(
        &path,
        &RobotPoseOptions::new(LengthUnit::Metres, quaternion),
    )
    .expect_err("refused");
    let message = error.to_string();
    eprintln!("{message}");
    assert!(message.contains("line 2"), "{message}");
    assert!(message.contains("looks like millimetres"), "{message}");
    assert!(message.ends_with(&path.display().to_string()), "{message}");
    let poses = read_robot_poses(
        &path,
        &RobotPoseOptions::new(LengthUnit::Millimetres, quaternion),
    )
    .expect("reads in millimetres");
    assert_eq!(poses[1].frame, "01.png");
    assert!((poses[1].base_from_flange.translation.vector.z - 0.6401).abs() < 1e-12);
    std::fs::remove_dir_all(&folder).ok();
}

#[test]
fn a_nan_in_a_robot_pose_file_is_refused_with_its_line() {
    let folder = std::env::temp_dir().join(format!("calib-hand-eye-nan-{}", std::process::id()));
    std::fs::create_dir_all(&folder).expect("temp folder");
    let path = folder.join("poses.txt");
    std::fs::write(
        &path,
        "# base_from_flange, row-major\n1 0 0 0.5 0 1 0 0.1 0 0 1 0.4 0 0 0 1\n\n1 0 0 0.5 0 1 0 NaN 0 0 1 0.4 0 0 0 1\n",
    )
    .expect("written");
    let error = read_robot_poses(
        &path,
        &RobotPoseOptions::new(LengthUnit::Metres, RotationConvention::Matrix),
    )
    .expect_err("refused");
    eprintln!("{error}");
    match error {
        CalibError::HandEye(HandEyeError::RobotPoseFile {
            problem: RobotPoseProblem::NotFinite { column, .. },
            location,
            file,
        }) => {
            assert_eq!(location, Location::Line(4));
            assert_eq!(column, "m13");
            assert_eq!(file, path.display().to_string());
        }
        other => panic!("expected a NaN error, got {other:?}"),
    }
    std::fs::remove_dir_all(&folder).ok();
}
