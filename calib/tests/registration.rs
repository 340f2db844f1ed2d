//! Registration against a known transform: recovery, an honest covariance
//! (Monte-Carlo NEES), residuals, refusals of bad input; deprojection
//! against `CameraModel::project` under distortion.

use calib::{deproject, register, CalibError, RegistrationOptions, RegistrationWarning, ScaleMode};
use geometry::{nees, rotation_error_rad, translation_error_m, CameraModel, Pose};
use nalgebra::{Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn robot_from_board() -> Pose {
    Pose::from_parts(
        Translation3::new(0.62, -0.21, 0.05),
        UnitQuaternion::from_euler_angles(0.02, -0.03, 2.4),
    )
}

/// Fixture features on a board (a little relief), metres.
fn features_in_board() -> Vec<Point3<f64>> {
    vec![
        Point3::new(0.02, 0.03, 0.0),
        Point3::new(0.27, 0.02, 0.0),
        Point3::new(0.26, 0.18, 0.0),
        Point3::new(0.03, 0.17, 0.0),
        Point3::new(0.15, 0.10, 0.04),
        Point3::new(0.10, 0.05, 0.01),
    ]
}

fn noisy(rng: &mut ChaCha8Rng, points: &[Point3<f64>], sigma_m: f64) -> Vec<Point3<f64>> {
    let normal = Normal::new(0.0, sigma_m).expect("sigma");
    points
        .iter()
        .map(|p| p + Vector3::from_fn(|_, _| normal.sample(rng)))
        .collect()
}

fn mean_nees(options: &RegistrationOptions, noise_m: f64, scale: f64, trials: usize) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let truth = robot_from_board();
    let from = features_in_board();
    let mut total = 0.0;
    for _ in 0..trials {
        // Noise on both sides: the board's features as measured, and the robot's touches.
        let measured_from = noisy(&mut rng, &from, noise_m / 2f64.sqrt());
        let exact_to: Vec<Point3<f64>> = from
            .iter()
            .map(|p| truth * Point3::from(p.coords * scale))
            .collect();
        let measured_to = noisy(&mut rng, &exact_to, noise_m / 2f64.sqrt());
        let registration = register(&measured_from, &measured_to, options).expect("registers");
        assert!(translation_error_m(&truth, &registration.to_from_from.pose) < 6.0 * noise_m);
        total += nees(&truth, &registration.to_from_from).expect("positive definite");
    }
    total / trials as f64
}

#[test]
fn covariance_is_consistent_over_400_noisy_registrations() {
    // Declared noise below the true 1 mm: the covariance rests on the
    // residual scatter (12 degrees of freedom, so E[NEES] = 6 · 12/10 = 7.2).
    let options = RegistrationOptions {
        measurement_sigma_m: 0.1e-3,
        ..RegistrationOptions::default()
    };
    let mean = mean_nees(&options, 1e-3, 1.0, 400);
    eprintln!("mean NEES, scatter-based sigma: {mean:.2}");
    assert!((3.0..=12.0).contains(&mean), "mean NEES {mean}");
    assert!((5.5..=9.0).contains(&mean), "mean NEES {mean} far from 7.2");

    // Declared noise equal to the true noise: the floor keeps it honest.
    let options = RegistrationOptions {
        measurement_sigma_m: 1e-3,
        ..RegistrationOptions::default()
    };
    let mean = mean_nees(&options, 1e-3, 1.0, 400);
    eprintln!("mean NEES, declared sigma: {mean:.2}");
    assert!((3.0..=12.0).contains(&mean), "mean NEES {mean}");
}

#[test]
fn estimated_scale_is_recovered_with_a_consistent_covariance() {
    let options = RegistrationOptions {
        scale: ScaleMode::Estimated,
        measurement_sigma_m: 0.1e-3,
    };
    let mean = mean_nees(&options, 1e-3, 1.02, 200);
    eprintln!("mean NEES with scale: {mean:.2}");
    assert!((3.0..=12.0).contains(&mean), "mean NEES {mean}");

    let from = features_in_board();
    let to: Vec<Point3<f64>> = from
        .iter()
        .map(|p| robot_from_board() * Point3::from(p.coords * 1.02))
        .collect();
    let registration = register(&from, &to, &options).expect("registers");
    assert!((registration.scale - 1.02).abs() < 1e-12);
    assert!(registration.scale_sigma > 0.0);
    assert!(registration.max_m < 1e-12);
    let rigid = register(&from, &to, &RegistrationOptions::default()).expect("registers");
    assert_eq!(rigid.scale, 1.0);
    assert!(
        rigid.rms_m > 1e-3,
        "a 2 % scale error shows in rigid residuals"
    );
}

#[test]
fn exact_points_give_the_transform_and_a_covariance_at_the_declared_noise() {
    let from = features_in_board();
    let to: Vec<Point3<f64>> = from.iter().map(|p| robot_from_board() * p).collect();
    let options = RegistrationOptions::default();
    let registration = register(&from, &to, &options).expect("registers");
    assert!(translation_error_m(&robot_from_board(), &registration.to_from_from.pose) < 1e-12);
    assert!(rotation_error_rad(&robot_from_board(), &registration.to_from_from.pose) < 1e-12);
    assert!(registration.max_m < 1e-12 && registration.rms_m < 1e-12);
    assert_eq!(registration.sigma_m, options.measurement_sigma_m);
    // Translation sigma per axis is about σ / sqrt(N) at the centroid.
    let (translation_sigma, _) = registration.to_from_from.sigmas();
    assert!(translation_sigma > options.measurement_sigma_m * (3.0 / 6.0f64).sqrt() * 0.9);
    assert!(
        registration.warnings.is_empty(),
        "{:?}",
        registration.warnings
    );
}

#[test]
fn residuals_point_at_the_misplaced_feature() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let from = features_in_board();
    let mut to = noisy(
        &mut rng,
        &from
            .iter()
            .map(|p| robot_from_board() * p)
            .collect::<Vec<_>>(),
        0.2e-3,
    );
    to[3] += Vector3::new(0.0, 0.008, 0.0);
    let registration = register(&from, &to, &RegistrationOptions::default()).expect("registers");
    assert_eq!(registration.residuals.len(), from.len());
    let worst = registration
        .residuals
        .iter()
        .max_by(|a, b| a.residual_m.total_cmp(&b.residual_m))
        .expect("residuals");
    assert_eq!(worst.index, 3);
    assert!((registration.max_m - worst.residual_m).abs() < 1e-15);
    for residual in &registration.residuals {
        let predicted = registration.map_point(&from[residual.index]);
        assert!((to[residual.index] - predicted - residual.residual_in_to).norm() < 1e-12);
    }
    let rms = (registration
        .residuals
        .iter()
        .map(|r| r.residual_m.powi(2))
        .sum::<f64>()
        / from.len() as f64)
        .sqrt();
    assert!((registration.rms_m - rms).abs() < 1e-15);
    assert!(registration
        .warnings
        .iter()
        .any(|w| matches!(w, RegistrationWarning::LargeResidual { index: 3, .. })));
    assert!(registration
        .warnings
        .iter()
        .any(|w| matches!(w, RegistrationWarning::ScatterAboveDeclared { .. })));
    // The outlier inflates the covariance through the scatter.
    assert!(registration.sigma_m > 1e-3);
}

#[test]
fn three_points_register_with_a_warning() {
    let from = &features_in_board()[..3];
    let to: Vec<Point3<f64>> = from.iter().map(|p| robot_from_board() * p).collect();
    let registration = register(from, &to, &RegistrationOptions::default()).expect("registers");
    assert!(registration
        .warnings
        .contains(&RegistrationWarning::MinimalPointCount));
    assert!(translation_error_m(&robot_from_board(), &registration.to_from_from.pose) < 1e-12);
}

#[test]
fn refuses_too_few_mismatched_collinear_or_non_finite_points() {
    let from = features_in_board();
    let to: Vec<Point3<f64>> = from.iter().map(|p| robot_from_board() * p).collect();
    let options = RegistrationOptions::default();
    assert_eq!(
        register(&from[..2], &to[..2], &options),
        Err(CalibError::TooFewPoints {
            found: 2,
            needed: 3
        })
    );
    assert_eq!(
        register(&from, &to[..4], &options),
        Err(CalibError::PointCountMismatch { from: 6, to: 4 })
    );
    let line: Vec<Point3<f64>> = (0..5)
        .map(|k| Point3::new(0.05 * f64::from(k), 0.02 * f64::from(k), 0.0))
        .collect();
    let line_to: Vec<Point3<f64>> = line.iter().map(|p| robot_from_board() * p).collect();
    let error = register(&line, &line_to, &options).expect_err("collinear");
    assert!(
        matches!(error, CalibError::CollinearPoints { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("one line"), "{error}");
    // Off the line by less than the measurement noise is still a line.
    let mut nearly = line.clone();
    nearly[2].z += 0.1e-3;
    let nearly_to: Vec<Point3<f64>> = nearly.iter().map(|p| robot_from_board() * p).collect();
    assert!(matches!(
        register(&nearly, &nearly_to, &options),
        Err(CalibError::CollinearPoints { .. })
    ));
    let mut broken = to.clone();
    broken[4].y = f64::NAN;
    assert_eq!(
        register(&from, &broken, &options),
        Err(CalibError::NonFinitePoint { index: 4 })
    );
    let bad_sigma = RegistrationOptions {
        measurement_sigma_m: 0.0,
        ..options
    };
    assert!(matches!(
        register(&from, &to, &bad_sigma),
        Err(CalibError::InvalidOption { .. })
    ));
}

#[test]
fn deprojection_inverts_projection_under_distortion() {
    let camera = CameraModel::new(
        1380.0,
        1376.0,
        951.0,
        547.0,
        &[-0.14, 0.09, 3e-4, -2e-4, -0.02, 0.01, 0.002, -0.001],
    );
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut worst_px: f64 = 0.0;
    let mut worst_m: f64 = 0.0;
    for _ in 0..500 {
        let pixel = Point2::new(rng.gen_range(0.0..1920.0), rng.gen_range(0.0..1080.0));
        let depth = rng.gen_range(0.3..3.0);
        let point = deproject(&camera, &pixel, depth).expect("deprojects");
        assert!(
            (point.z - depth).abs() < 1e-15,
            "depth along the optical axis"
        );
        let back = camera.project(&point).expect("projects");
        worst_px = worst_px.max((back - pixel).norm());
        // And the other way round: a point seen, then deprojected at its z.
        let truth = Point3::new(
            rng.gen_range(-0.8..0.8),
            rng.gen_range(-0.45..0.45),
            rng.gen_range(0.8..2.0),
        );
        if let Some(seen) = camera.project(&truth) {
            let again = deproject(&camera, &seen, truth.z).expect("deprojects");
            worst_m = worst_m.max((again - truth).norm());
        }
    }
    eprintln!("deprojection round trip: {worst_px:.2e} px, {worst_m:.2e} m");
    assert!(worst_px < 1e-6, "{worst_px} px");
    assert!(worst_m < 1e-9, "{worst_m} m");
    assert!(matches!(
        deproject(&camera, &Point2::new(10.0, 10.0), 0.0),
        Err(CalibError::NotDeprojectable { .. })
    ));
    assert!(deproject(&camera, &Point2::new(10.0, 10.0), f64::NAN).is_err());
    // Far outside the one-to-one region of a strongly folding lens.
    let folding = CameraModel::new(500.0, 500.0, 320.0, 240.0, &[-0.4]);
    assert!(deproject(&folding, &Point2::new(5000.0, 240.0), 1.0).is_err());
}
