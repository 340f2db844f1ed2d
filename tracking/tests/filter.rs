//! The SE(3) filter against the slide: a robot base sliding 10 cm
//! in 0.8 s and stopping, measured at 30 Hz with 0.3 mm / 0.02° noise —
//! lag, error while moving, settling after the stop, jitter at rest,
//! outliers refused, loss after the timeout. Synthetic measurements; the
//! rendered sequence is the job of the accuracy tools.
#![allow(clippy::unwrap_used)]

use geometry::{perturb, Covariance6, Pose, PoseWithCovariance, Tangent6};
use nalgebra::{Translation3, UnitQuaternion, Vector3, Vector6};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use tracking::{FilterOutput, FilterParams, PoseFilter};

const RATE_HZ: f64 = 30.0;
const SLIDE_M: f64 = 0.1;
const SLIDE_SECS: f64 = 0.8;
const START_SECS: f64 = 1.0;
const SIGMA_M: f64 = 3e-4;
const SIGMA_RAD: f64 = 0.02 * std::f64::consts::PI / 180.0;

/// The true x of the base at time `t`: at rest, a smooth slide, at rest.
fn true_x(t: f64) -> f64 {
    let s = ((t - START_SECS) / SLIDE_SECS).clamp(0.0, 1.0);
    0.5 * SLIDE_M * (1.0 - (std::f64::consts::PI * s).cos())
}

fn true_pose(t: f64) -> Pose {
    Pose::from_parts(
        Translation3::new(0.6 + true_x(t), 0.1, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3),
    )
}

fn covariance() -> Covariance6 {
    Covariance6::from_diagonal(&Vector6::new(
        SIGMA_M * SIGMA_M,
        SIGMA_M * SIGMA_M,
        SIGMA_M * SIGMA_M,
        SIGMA_RAD * SIGMA_RAD,
        SIGMA_RAD * SIGMA_RAD,
        SIGMA_RAD * SIGMA_RAD,
    ))
}

fn measure(rng: &mut ChaCha8Rng, t: f64) -> PoseWithCovariance {
    let translation = Normal::new(0.0, SIGMA_M).unwrap();
    let rotation = Normal::new(0.0, SIGMA_RAD).unwrap();
    let noise = Tangent6::new(
        translation.sample(rng),
        translation.sample(rng),
        translation.sample(rng),
        rotation.sample(rng),
        rotation.sample(rng),
        rotation.sample(rng),
    );
    PoseWithCovariance::new(perturb(&true_pose(t), &noise), covariance())
}

/// Stamps and filtered x, raw x, 0.95 moving average x over the sequence.
fn run(seed: u64) -> Vec<(f64, f64, f64, f64, PoseWithCovariance)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut filter = PoseFilter::new(FilterParams::default());
    let mut average: Option<f64> = None;
    let mut rows = Vec::new();
    let frames = ((START_SECS + SLIDE_SECS + 1.2) * RATE_HZ) as usize;
    for frame in 0..frames {
        let t = frame as f64 / RATE_HZ;
        let measured = measure(&mut rng, t);
        let raw = measured.pose.translation.x;
        let smoothed = average.map_or(raw, |old| 0.95 * old + 0.05 * raw);
        average = Some(smoothed);
        let FilterOutput::Tracked(estimate) = filter.step(t, Some(&measured)) else {
            panic!("frame {frame}: not tracked");
        };
        rows.push((t, estimate.pose.translation.x, raw, smoothed, estimate));
    }
    rows
}

/// The delay τ that best aligns `x(t)` with the truth at `t − τ`, s.
fn lag_secs(rows: &[(f64, f64)]) -> f64 {
    let moving: Vec<&(f64, f64)> = rows
        .iter()
        .filter(|(t, _)| *t > START_SECS && *t < START_SECS + SLIDE_SECS)
        .collect();
    (0..400)
        .map(|ms| f64::from(ms) / 1000.0)
        .min_by(|a, b| {
            let cost = |tau: f64| {
                moving
                    .iter()
                    .map(|(t, x)| (x - 0.6 - true_x(t - tau)).powi(2))
                    .sum::<f64>()
            };
            cost(*a).total_cmp(&cost(*b))
        })
        .unwrap()
}

#[test]
fn the_slide_is_followed_without_lag_and_settles_after_the_stop() {
    let rows = run(7);
    let filtered: Vec<(f64, f64)> = rows.iter().map(|r| (r.0, r.1)).collect();
    let averaged: Vec<(f64, f64)> = rows.iter().map(|r| (r.0, r.3)).collect();
    let lag = lag_secs(&filtered);
    let average_lag = lag_secs(&averaged);
    let moving: Vec<f64> = rows
        .iter()
        .filter(|r| r.0 > START_SECS && r.0 < START_SECS + SLIDE_SECS)
        .map(|r| (r.1 - 0.6 - true_x(r.0)).powi(2))
        .collect();
    let rms_mm = 1e3 * (moving.iter().sum::<f64>() / moving.len() as f64).sqrt();
    let stop = START_SECS + SLIDE_SECS;
    let settled = rows
        .iter()
        .filter(|r| r.0 >= stop)
        .find(|r| {
            rows.iter()
                .filter(|later| later.0 >= r.0)
                .all(|later| (later.1 - 0.6 - SLIDE_MM / 1e3).abs() < 2e-3)
        })
        .map(|r| r.0 - stop)
        .unwrap();
    // Jitter at rest: the last second, filtered against raw.
    let rest: Vec<&(f64, f64, f64, f64, PoseWithCovariance)> =
        rows.iter().filter(|r| r.0 > stop + 0.5).collect();
    let spread = |values: Vec<f64>| {
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt()
    };
    let filtered_jitter = spread(rest.iter().map(|r| r.1).collect());
    let raw_jitter = spread(rest.iter().map(|r| r.2).collect());
    eprintln!(
        "lag {:.0} ms (0.95 moving average: {:.0} ms), RMS while moving {rms_mm:.2} mm, within 2 mm {:.0} ms after the stop, jitter at rest {:.3} mm (raw {:.3} mm)",
        1e3 * lag,
        1e3 * average_lag,
        1e3 * settled,
        1e3 * filtered_jitter,
        1e3 * raw_jitter
    );
    assert!(lag <= 0.040, "lag {lag:.3} s");
    assert!(average_lag > 0.2, "the moving average lags ~250 ms");
    assert!(rms_mm <= 1.5, "RMS {rms_mm:.2} mm");
    assert!(settled <= 0.2, "settled after {settled:.3} s");
    assert!(filtered_jitter < raw_jitter);
}

const SLIDE_MM: f64 = SLIDE_M * 1e3;

#[test]
fn the_covariance_at_rest_is_honest() {
    let mut total = 0.0;
    let mut count = 0;
    for seed in 0..20 {
        let rows = run(100 + seed);
        for row in rows.iter().filter(|r| r.0 > START_SECS + SLIDE_SECS + 0.5) {
            total += geometry::nees(&true_pose(row.0), &row.4).unwrap();
            count += 1;
        }
    }
    let mean = total / f64::from(count);
    eprintln!("mean NEES at rest over {count} estimates: {mean:.2}");
    assert!((3.0..=12.0).contains(&mean), "mean NEES {mean:.2}");
}

#[test]
fn an_outlier_is_refused_and_a_silent_target_is_lost() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut filter = PoseFilter::new(FilterParams::default());
    for frame in 0..30 {
        let t = f64::from(frame) / RATE_HZ;
        filter.step(t, Some(&measure(&mut rng, t)));
    }
    // A 5 cm jump in one frame: refused, the prediction is reported.
    let t = 30.0 / RATE_HZ;
    let mut jumped = measure(&mut rng, t);
    jumped.pose.translation.vector.x += 0.05;
    match filter.step(t, Some(&jumped)) {
        FilterOutput::Predicted(estimate) => {
            let error = (estimate.pose.translation.x - true_pose(t).translation.x).abs();
            assert!(error < 1e-3, "{error}");
        }
        other => panic!("the outlier was not refused: {other:?}"),
    }
    // Silent beyond the 0.5 s timeout: lost, never coasted.
    let mut last = None;
    for frame in 31..50 {
        last = Some(filter.step(f64::from(frame) / RATE_HZ, None));
    }
    assert_eq!(last, Some(FilterOutput::Lost));
    // Measured again: tracked again, from the measurement.
    let t = 50.0 / RATE_HZ;
    assert!(matches!(
        filter.step(t, Some(&measure(&mut rng, t))),
        FilterOutput::Tracked(_)
    ));
}
