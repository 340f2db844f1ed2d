//! Hand-eye calibration on seeded synthetic scenes with ground truth: both
//! setups, the refined result against every closed form, the honesty of the
//! covariance (NEES), outlier views, and both observation kinds.

mod hand_eye_common;

use calib::hand_eye::{
    calibrate_hand_eye, HandEyeOptions, HandEyeResult, HandEyeSetup, HandEyeView, Mounting,
    RobustLoss, TargetObservation,
};
use charuco::{solve_pose, PoseSolverParams};
use geometry::{nees, perturb, rotation_error_rad, translation_error_m, Pose, Tangent6};
use hand_eye_common::{synthetic_scene, Scene, SceneSpec};

fn setup(mounting: Mounting) -> HandEyeSetup {
    HandEyeSetup::new(mounting, "front", "board")
}

fn calibrate(scene: &Scene) -> HandEyeResult {
    calibrate_hand_eye(
        &setup(scene.mounting),
        &scene.views,
        Some(&scene.camera),
        &HandEyeOptions::default(),
    )
    .unwrap_or_else(|error| panic!("{:?}: {error}", scene.mounting))
}

/// Translation (mm) and rotation (°) errors of a camera transform.
fn errors(truth: &Pose, estimate: &Pose) -> (f64, f64) {
    (
        translation_error_m(truth, estimate) * 1e3,
        rotation_error_rad(truth, estimate).to_degrees(),
    )
}

/// Seeds over which accuracy is measured: one draw of 20 views says little
/// (with the robot's 0.1 mm noise the camera offset's σ is ~0.04 mm per axis),
/// the RMS over twenty says what the calibration achieves.
const ACCURACY_SEEDS: u64 = 20;

#[test]
fn refined_transforms_meet_0p1_mm_and_0p03_deg_and_beat_every_closed_form() {
    for mounting in [Mounting::EyeInHand, Mounting::EyeToHand] {
        let name = setup(mounting).camera_transform_name();
        // Per method (3 closed forms, then refined): Σ squared errors, mm² and °².
        let mut sums = [[0.0f64; 2]; 4];
        let mut refined_best = 0;
        let mut target_sums = [0.0f64; 2];
        eprintln!("\n{name}: errors against the truth, 20 views, 0.2 px, robot 0.1 mm / 0.01°");
        eprintln!(
            "{:>4} | {:>19} | {:>19} | {:>19} | {:>19} | {:>15}",
            "seed",
            "Tsai–Lenz mm / °",
            "Park–Martin mm / °",
            "Daniilidis mm / °",
            "refined mm / °",
            "refined 1σ"
        );
        for seed in 0..ACCURACY_SEEDS {
            let scene = synthetic_scene(mounting, 100 + seed, SceneSpec::default());
            let result = calibrate(&scene);
            assert_eq!(
                result.closed_form.len(),
                3,
                "{mounting:?}: every method solves"
            );
            assert!(
                result.views_rejected.is_empty(),
                "{:?}",
                result.views_rejected
            );
            let truth = &scene.true_parent_from_camera;
            let mut cells = Vec::new();
            let estimates = result
                .closed_form
                .iter()
                .map(|estimate| &estimate.parent_from_camera)
                .chain([&result.parent_from_camera.pose]);
            let mut seed_errors = Vec::new();
            for (index, estimate) in estimates.enumerate() {
                let (mm, deg) = errors(truth, estimate);
                sums[index][0] += mm * mm;
                sums[index][1] += deg * deg;
                cells.push(format!("{mm:>8.4} / {deg:>8.5}"));
                seed_errors.push((mm, deg));
            }
            let refined = seed_errors[3];
            if seed_errors[..3]
                .iter()
                .all(|(mm, deg)| refined.0 < *mm && refined.1 < *deg)
            {
                refined_best += 1;
            }
            let (target_mm, target_deg) = errors(
                &scene.true_parent_from_target,
                &result.parent_from_target.pose,
            );
            target_sums[0] += target_mm * target_mm;
            target_sums[1] += target_deg * target_deg;
            let (sigma_m, sigma_rad) = result.parent_from_camera.sigmas();
            eprintln!(
                "{seed:>4} | {} | {:.3} / {:.4}",
                cells.join(" | "),
                sigma_m * 1e3,
                sigma_rad.to_degrees()
            );
            if seed == 0 {
                eprintln!("{}", result.comparison_table());
            }
        }
        let rms = |sum: f64| (sum / ACCURACY_SEEDS as f64).sqrt();
        let labels = ["Tsai–Lenz", "Park–Martin", "Daniilidis", "refined"];
        eprintln!("RMS over {ACCURACY_SEEDS} seeds:");
        for (label, sum) in labels.iter().zip(&sums) {
            eprintln!("  {label:<12} {:.4} mm  {:.5}°", rms(sum[0]), rms(sum[1]));
        }
        eprintln!(
            "  {} refined: {:.4} mm  {:.5}°; refined beats all three closed forms in both in {refined_best}/{ACCURACY_SEEDS} seeds",
            setup(mounting).target_transform_name(),
            rms(target_sums[0]),
            rms(target_sums[1])
        );
        let (refined_mm, refined_deg) = (rms(sums[3][0]), rms(sums[3][1]));
        assert!(refined_mm <= 0.1, "{mounting:?}: RMS {refined_mm:.4} mm");
        assert!(refined_deg <= 0.03, "{mounting:?}: RMS {refined_deg:.5}°");
        for (label, sum) in labels.iter().zip(&sums).take(3) {
            assert!(
                refined_mm < rms(sum[0]) && refined_deg < rms(sum[1]),
                "{mounting:?}: refined {refined_mm:.4} mm / {refined_deg:.5}° is not better than \
                 {label} {:.4} mm / {:.5}°",
                rms(sum[0]),
                rms(sum[1])
            );
        }
    }
}

#[test]
fn camera_transform_covariance_is_honest_over_50_trials() {
    const TRIALS: u64 = 50;
    for mounting in [Mounting::EyeInHand, Mounting::EyeToHand] {
        let mut total = 0.0;
        for trial in 0..TRIALS {
            let scene = synthetic_scene(mounting, 1000 + trial, SceneSpec::default());
            let result = calibrate(&scene);
            total += nees(&scene.true_parent_from_camera, &result.parent_from_camera)
                .expect("positive definite");
        }
        let mean = total / TRIALS as f64;
        eprintln!("{mounting:?}: mean NEES of the camera transform over {TRIALS} trials: {mean:.2} (ideal 6)");
        assert!(
            (3.0..=12.0).contains(&mean),
            "{mounting:?}: mean NEES {mean:.2}"
        );
    }
}

#[test]
fn rejects_a_view_whose_robot_pose_is_off_and_keeps_the_accuracy() {
    let mut scene = synthetic_scene(Mounting::EyeInHand, 21, SceneSpec::default());
    let wrong = 7;
    scene.views[wrong].base_from_flange = perturb(
        &scene.views[wrong].base_from_flange,
        &Tangent6::new(0.004, -0.003, 0.002, 0.004, 0.0, -0.003),
    );
    let result = calibrate(&scene);
    assert_eq!(
        result.views_rejected.len(),
        1,
        "{:?}",
        result.views_rejected
    );
    assert_eq!(result.views_rejected[0].view, scene.views[wrong].name);
    eprintln!("rejected: {:?}", result.views_rejected[0]);
    let (mm, deg) = errors(
        &scene.true_parent_from_camera,
        &result.parent_from_camera.pose,
    );
    assert!(mm <= 0.1 && deg <= 0.03, "{mm:.4} mm / {deg:.5}°");
    assert_eq!(result.views_used(), scene.views.len() - 1);
}

#[test]
fn gross_corner_outliers_are_down_weighted_by_both_losses() {
    let mut scene = synthetic_scene(Mounting::EyeToHand, 51, SceneSpec::default());
    // Every 19th corner of every view misdetected by 12 px.
    let mut shifted = 0;
    for view in &mut scene.views {
        let TargetObservation::Points(points) = &mut view.observation else {
            unreachable!("synthetic scenes observe points");
        };
        for point in points.iter_mut().skip(shifted % 19).step_by(19) {
            point.pixel.x += 12.0;
            shifted += 1;
        }
    }
    for loss in [RobustLoss::Huber, RobustLoss::Cauchy] {
        let options = HandEyeOptions {
            loss,
            ..HandEyeOptions::default()
        };
        let result = calibrate_hand_eye(
            &setup(scene.mounting),
            &scene.views,
            Some(&scene.camera),
            &options,
        )
        .expect("calibrates");
        let (mm, deg) = errors(
            &scene.true_parent_from_camera,
            &result.parent_from_camera.pose,
        );
        eprintln!(
            "{loss:?} with {shifted} corners 12 px off: {mm:.4} mm / {deg:.5}°, σ̂ {:.3} px",
            result.pixel_sigma_px.unwrap_or(f64::NAN)
        );
        assert!(mm <= 0.2 && deg <= 0.03, "{loss:?}: {mm:.4} mm / {deg:.5}°");
        assert!(
            result.pixel_sigma_px.is_some_and(|sigma| sigma < 0.4),
            "{loss:?}: σ̂ {:?} px",
            result.pixel_sigma_px
        );
    }
}

#[test]
fn given_target_poses_with_covariance_give_the_same_accuracy() {
    for (mounting, seed) in [(Mounting::EyeInHand, 31), (Mounting::EyeToHand, 32)] {
        let scene = synthetic_scene(mounting, seed, SceneSpec::default());
        let views: Vec<HandEyeView> = scene
            .views
            .iter()
            .map(|view| {
                let TargetObservation::Points(points) = &view.observation else {
                    unreachable!("synthetic scenes observe points");
                };
                let estimate =
                    solve_pose(points, &scene.camera, &PoseSolverParams::default()).expect("pose");
                HandEyeView {
                    observation: TargetObservation::Pose(estimate.camera_from_target),
                    ..view.clone()
                }
            })
            .collect();
        let result = calibrate_hand_eye(&setup(mounting), &views, None, &HandEyeOptions::default())
            .expect("calibrates");
        let (mm, deg) = errors(
            &scene.true_parent_from_camera,
            &result.parent_from_camera.pose,
        );
        eprintln!(
            "{mounting:?} from given poses: {mm:.4} mm / {deg:.5}°, variance factor {:.2}",
            result.pose_variance_factor.unwrap_or(f64::NAN)
        );
        assert!(
            mm <= 0.15 && deg <= 0.03,
            "{mounting:?}: {mm:.4} mm / {deg:.5}°"
        );
        assert!(result.residual_px.is_none());
    }
}

#[test]
fn contract_json_has_the_shape_of_interface_section_4() {
    let scene = synthetic_scene(
        Mounting::EyeToHand,
        41,
        SceneSpec {
            views: 8,
            ..SceneSpec::default()
        },
    );
    let result = calibrate(&scene);
    let json = result.to_contract_json();
    assert_eq!(json["kind"], "hand-eye");
    assert_eq!(json["setup"], "eye-to-hand");
    let transforms = json["transforms"].as_array().expect("transforms");
    assert_eq!(transforms.len(), 2);
    assert_eq!(transforms[0]["parent"], "base");
    assert_eq!(transforms[0]["child"], "front");
    assert_eq!(transforms[1]["parent"], "flange");
    assert_eq!(transforms[1]["child"], "board");
    for transform in transforms {
        assert_eq!(transform["translation"].as_array().map(Vec::len), Some(3));
        assert_eq!(transform["rotation"].as_array().map(Vec::len), Some(4));
        assert_eq!(transform["covariance"].as_array().map(Vec::len), Some(36));
    }
    let covariance: Vec<f64> = transforms[0]["covariance"]
        .as_array()
        .expect("covariance")
        .iter()
        .map(|value| value.as_f64().expect("number"))
        .collect();
    assert_eq!(covariance[1], result.parent_from_camera.covariance[(0, 1)]);
    assert_eq!(
        covariance[6 * 3 + 4],
        result.parent_from_camera.covariance[(3, 4)]
    );
    assert_eq!(json["views_used"], 8);
    assert!(json["views_rejected"].as_array().is_some_and(Vec::is_empty));
    assert!(json["residual_px"]["rms"]
        .as_f64()
        .is_some_and(|rms| rms > 0.1 && rms < 0.4));
    assert!(json["residual_px"]["max"].as_f64().is_some());
    assert!(json["warnings"].is_array());
    assert!(json["target_spread"]["translation_mm"].as_f64().is_some());
    let keys: Vec<&String> = json.as_object().expect("object").keys().collect();
    assert_eq!(
        keys.len(),
        8,
        "exactly kind, setup, transforms, views_used, views_rejected, residual_px, target_spread (beyond the contract: the consistency over views), warnings: {keys:?}"
    );
}

/// A common complaint about hand-eye tools: the answer moves when the
/// samples are shuffled. Ours does not (all pairs of views, one joint fit).
#[test]
fn shuffling_the_views_does_not_move_the_result() {
    for mounting in [Mounting::EyeInHand, Mounting::EyeToHand] {
        let scene = synthetic_scene(mounting, 77, SceneSpec::default());
        let forward = calibrate(&scene);
        let mut shuffled = Scene {
            views: scene.views.clone(),
            ..synthetic_scene(mounting, 77, SceneSpec::default())
        };
        // A fixed permutation: reversed, then odd positions first.
        shuffled.views.reverse();
        let (odd, even): (Vec<_>, Vec<_>) = shuffled
            .views
            .into_iter()
            .enumerate()
            .partition(|(index, _)| index % 2 == 1);
        shuffled.views = odd.into_iter().chain(even).map(|(_, view)| view).collect();
        let permuted = calibrate(&shuffled);
        let (t_mm, r_deg) = errors(
            &forward.parent_from_camera.pose,
            &permuted.parent_from_camera.pose,
        );
        eprintln!("{mounting:?}: shuffled views move the result by {t_mm:.2e} mm, {r_deg:.2e}°");
        assert!(t_mm < 1e-4 && r_deg < 1e-5, "{t_mm} mm, {r_deg}°");
    }
}

/// A robot five times noisier than declared: the refinement measures it
/// from the robot corrections, says so, and its covariance stays honest.
#[test]
fn a_robot_noisier_than_declared_is_measured_and_the_covariance_stays_honest() {
    const TRIALS: u64 = 30;
    let spec = || SceneSpec {
        robot_translation_sigma_m: 5e-4,
        robot_rotation_sigma_rad: 0.05f64.to_radians(),
        ..SceneSpec::default()
    };
    for mounting in [Mounting::EyeInHand, Mounting::EyeToHand] {
        let (mut total, mut warned) = (0.0, 0);
        for trial in 0..TRIALS {
            let scene = synthetic_scene(mounting, 3000 + trial, spec());
            // Declared: the default 0.1 mm / 0.01°.
            let result = calibrate(&scene);
            total += nees(&scene.true_parent_from_camera, &result.parent_from_camera)
                .expect("positive definite");
            warned += usize::from(result.warnings.iter().any(|w| w.contains("noisier than")));
        }
        let mean = total / TRIALS as f64;
        eprintln!("{mounting:?}: robot 5× noisier than declared: mean NEES {mean:.2}, warned in {warned} of {TRIALS}");
        assert!(
            (3.0..=12.0).contains(&mean),
            "{mounting:?}: mean NEES {mean:.2}"
        );
        assert_eq!(warned, TRIALS as usize);
    }
}
