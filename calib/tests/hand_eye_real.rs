//! Hand-eye calibration on real data from `../shared/data/real` (skipped,
//! visibly, when the folder is absent).

mod hand_eye_common;

use calib::hand_eye::{
    calibrate_hand_eye, read_robot_poses, HandEyeOptions, HandEyeSetup, HandEyeView, LengthUnit,
    Mounting, RobotPoseOptions, RotationConvention, TargetObservation, ViewFit,
};
use geometry::{pose_from_rotation_translation, Covariance6, Pose, PoseWithCovariance};
use hand_eye_common::shared_folder;
use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3, Vector6};

/// A 4×4 row-major nested JSON matrix as a pose.
fn pose_of(matrix: &serde_json::Value) -> Pose {
    let rows = matrix.as_array().expect("rows");
    let homogeneous = Matrix4::from_fn(|row, column| {
        rows[row].as_array().expect("row")[column]
            .as_f64()
            .expect("number")
    });
    let rotation: Matrix3<f64> = homogeneous.fixed_view::<3, 3>(0, 0).into();
    let translation: Vector3<f64> = homogeneous.fixed_view::<3, 1>(0, 3).into();
    pose_from_rotation_translation(&rotation, &translation)
}

/// The data set's README gives the scatter of the board-in-flange pose over
/// the 50 samples, 4.6 mm / 0.09° (RMS over three axes): per axis 2.7 mm and
/// 0.05°, taken as the board-pose covariance (the robot's share is small).
fn board_pose_covariance() -> Covariance6 {
    let translation = (4.6e-3 / 3f64.sqrt()).powi(2);
    let rotation = (0.09f64.to_radians() / 3f64.sqrt()).powi(2);
    Covariance6::from_diagonal(&Vector6::new(
        translation,
        translation,
        translation,
        rotation,
        rotation,
        rotation,
    ))
}

#[test]
fn moveit_eye_to_hand_samples_give_the_upstream_camera_pose() {
    let Some(folder) = shared_folder("data/real/handeye-moveitcal-posesamples-eyetohand") else {
        return;
    };
    let text = std::fs::read_to_string(folder.join("pose_samples.json")).expect("readable");
    let samples: serde_json::Value = serde_json::from_str(&text).expect("JSON");
    let views: Vec<HandEyeView> = samples
        .as_array()
        .expect("array of pairs")
        .iter()
        .enumerate()
        .map(|(index, pair)| HandEyeView {
            name: format!("sample {index}"),
            // eef_wrt_world = base_from_flange, obj_wrt_sensor = camera_from_target.
            base_from_flange: pose_of(&pair[0]),
            observation: TargetObservation::Pose(PoseWithCovariance::new(
                pose_of(&pair[1]),
                board_pose_covariance(),
            )),
        })
        .collect();
    assert_eq!(views.len(), 50);
    let result = calibrate_hand_eye(
        &HandEyeSetup::new(Mounting::EyeToHand, "camera", "board"),
        &views,
        None,
        &HandEyeOptions::default(),
    )
    .expect("calibrates");

    // Upstream: t = (0.659, -0.249, 0.830) m, Eigen eulerAngles(0, 1, 2) =
    // (0.230, -2.540, 1.950) rad, i.e. R = Rx(a) · Ry(b) · Rz(c).
    let expected_rotation = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.230)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), -2.540)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), 1.950);
    let expected = pose_from_rotation_translation(
        expected_rotation.matrix(),
        &Vector3::new(0.659, -0.249, 0.830),
    );
    let base_from_camera = &result.parent_from_camera;
    let t = base_from_camera.pose.translation.vector;
    let translation_mm = geometry::translation_error_m(&expected, &base_from_camera.pose) * 1e3;
    let rotation_deg = geometry::rotation_error_rad(&expected, &base_from_camera.pose).to_degrees();
    let (sigma_m, sigma_rad) = base_from_camera.sigmas();
    eprintln!("{}", result.comparison_table());
    eprintln!(
        "base_from_camera t = ({:.4}, {:.4}, {:.4}) m; against upstream {translation_mm:.2} mm / \
         {rotation_deg:.3}° (1σ {:.2} mm / {:.3}°); {} views used, {} rejected, target-pose \
         variance factor {:.2}",
        t.x,
        t.y,
        t.z,
        sigma_m * 1e3,
        sigma_rad.to_degrees(),
        result.views_used(),
        result.views_rejected.len(),
        result.pose_variance_factor.unwrap_or(f64::NAN),
    );
    for rejected in &result.views_rejected {
        eprintln!("  rejected {}: {}", rejected.view, rejected.reason);
    }
    for warning in &result.warnings {
        eprintln!("  warning: {warning}");
    }
    let worst = result
        .views
        .iter()
        .filter_map(|view| match view.fit {
            ViewFit::Pose {
                translation_m,
                rotation_rad,
                ..
            } => Some((translation_m, rotation_rad)),
            ViewFit::Pixels { .. } => None,
        })
        .fold((0.0f64, 0.0f64), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    eprintln!(
        "largest target-pose residual {:.2} mm / {:.3}°",
        worst.0 * 1e3,
        worst.1.to_degrees()
    );
    assert!(
        translation_mm <= 2.0,
        "{translation_mm:.2} mm from upstream"
    );
    assert!(rotation_deg <= 0.5, "{rotation_deg:.3}° from upstream");
    assert!(
        result.views_used() >= 45,
        "{} views used",
        result.views_used()
    );
    assert_eq!(result.closed_form.len(), 3);
    for estimate in &result.closed_form {
        assert!(
            geometry::translation_error_m(&expected, &estimate.parent_from_camera) <= 2e-3,
            "{}",
            estimate.method.name()
        );
    }
}

#[test]
fn kuka_robot_poses_read_as_row_major_base_from_flange_matrices() {
    let Some(folder) = shared_folder("data/real/handeye-ali2019-kuka2-eyeinhand") else {
        return;
    };
    let path = folder.join("RobotPosesVec.txt");
    let poses = read_robot_poses(
        &path,
        &RobotPoseOptions::new(LengthUnit::Metres, RotationConvention::Matrix),
    )
    .expect("reads");
    assert_eq!(poses.len(), 28);
    assert_eq!(poses[0].frame, "0");
    assert_eq!(poses[27].frame, "27");
    // The first line: rotation rows (-0.840, -0.439, -0.319), …, t = (-0.567, 1.130, 0.606).
    let first = &poses[0].base_from_flange;
    assert!(
        (first.translation.vector - Vector3::new(-0.567412354, 1.129812866, 0.606329834)).norm()
            < 1e-9
    );
    let rotation = first.rotation.to_rotation_matrix();
    assert!((rotation[(0, 0)] + 0.839981243).abs() < 1e-6);
    assert!((rotation[(2, 1)] - 0.124289586).abs() < 1e-6);
    // Plausible for a KUKA arm: flange within reach, relative rotations
    // between consecutive images of the order of the README's 9–50°.
    let mut relative_deg = Vec::new();
    for pair in poses.windows(2) {
        let reach = pair[1].base_from_flange.translation.vector.norm();
        assert!((0.3..3.0).contains(&reach), "reach {reach:.3} m");
        relative_deg.push(
            pair[0]
                .base_from_flange
                .rotation
                .angle_to(&pair[1].base_from_flange.rotation)
                .to_degrees(),
        );
    }
    relative_deg.sort_by(f64::total_cmp);
    let median = relative_deg[relative_deg.len() / 2];
    eprintln!(
        "KUKA: 28 poses, consecutive relative rotation median {median:.1}°, range {:.1}–{:.1}°",
        relative_deg[0],
        relative_deg[relative_deg.len() - 1]
    );
    assert!((2.0..90.0).contains(&median), "median {median:.1}°");
    // Read as millimetres the same numbers are refused: the flange would
    // never leave a 2 cm ball around the base.
    assert!(read_robot_poses(
        &path,
        &RobotPoseOptions::new(LengthUnit::Millimetres, RotationConvention::Matrix),
    )
    .is_err());
}
