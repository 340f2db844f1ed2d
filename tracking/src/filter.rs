//! A per-target filter on SE(3): what replaces the original tracker's 0.95
//! moving average (a 0.67 s time constant at 30 Hz). A Kalman filter on the
//! pose and, for the constant-velocity model, its twist, in the `geometry`
//! crate's error convention (`δt = t* − t`, `δθ = log(R* Rᵀ)`, about the
//! parent's axes). Measurements far outside the predicted uncertainty are
//! refused (innovation gating); a target not measured for longer than the
//! timeout is lost — never coasted silently.

use geometry::{perturb, pose_error, Covariance6, Pose, PoseWithCovariance, Tangent6};
use nalgebra::{SMatrix, SVector, Vector3};

/// χ²₆ at 0.999: a measurement this far out is an outlier, not motion.
pub const GATE_CHI2_6: f64 = 22.46;
/// χ²₆ at 0.99: a measurement beyond this is a manoeuvre (the target
/// started or stopped moving) unless it is an outlier: the step is predicted
/// again with the driving noise raised by [`MANOEUVRE_NOISE_FACTOR`].
const MANOEUVRE_CHI2_6: f64 = 16.81;
/// How much more driving noise a manoeuvre is allowed.
const MANOEUVRE_NOISE_FACTOR: f64 = 100.0;
/// Consecutive refused measurements after which the filter believes the
/// measurements again (the target really moved: restart from them).
const RESTART_AFTER_REFUSALS: usize = 3;

/// The motion model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionModel {
    /// The pose is constant up to a random walk.
    ConstantPose,
    /// The twist is constant up to white acceleration noise.
    ConstantVelocity,
}

/// Tuning of the filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterParams {
    pub model: MotionModel,
    /// Spectral density of the driving noise of translation: m²/s for the
    /// random walk, m²/s³ for white acceleration.
    pub translation_noise: f64,
    /// The same for rotation: rad²/s, rad²/s³.
    pub rotation_noise: f64,
    /// A target not measured for this long is lost, s.
    pub timeout_secs: f64,
}

impl FilterParams {
    /// The defaults of `model` (the driving noise has the model's units).
    pub fn for_model(model: MotionModel) -> FilterParams {
        match model {
            MotionModel::ConstantVelocity => FilterParams::default(),
            // A resting target: about 0.06 mm and 0.02° of drift per 30 Hz
            // frame; anything faster is a manoeuvre.
            MotionModel::ConstantPose => FilterParams {
                model,
                translation_noise: 1e-7,
                rotation_noise: 1e-7,
                ..FilterParams::default()
            },
        }
    }
}

impl Default for FilterParams {
    /// Constant velocity, quiet (a base at rest or gliding: about 2 cm/s²
    /// and 3°/s² of unexplained acceleration over a 30 Hz frame); starts and
    /// stops are manoeuvres, met with a hundred times that.
    fn default() -> Self {
        FilterParams {
            model: MotionModel::ConstantVelocity,
            translation_noise: 0.0003,
            rotation_noise: 0.001,
            timeout_secs: 0.5,
        }
    }
}

/// What the filter says at one stamp.
#[derive(Debug, Clone, PartialEq)]
pub enum FilterOutput {
    /// Measured at this stamp and fused.
    Tracked(PoseWithCovariance),
    /// Not measured (or the measurement was refused) at this stamp, but
    /// within the timeout: the prediction, its covariance grown accordingly.
    Predicted(PoseWithCovariance),
    /// Not measured for longer than the timeout (or never): no pose.
    Lost,
}

/// State dimension: pose error (6) and twist (6).
type State12 = SVector<f64, 12>;
type Matrix12 = SMatrix<f64, 12, 12>;

/// One target's filter.
#[derive(Debug, Clone)]
pub struct PoseFilter {
    params: FilterParams,
    pose: Option<Pose>,
    /// Linear and angular velocity about the parent's axes.
    twist: Tangent6,
    covariance: Matrix12,
    stamp: f64,
    last_measured: f64,
    refused_in_a_row: usize,
}

impl PoseFilter {
    pub fn new(params: FilterParams) -> PoseFilter {
        PoseFilter {
            params,
            pose: None,
            twist: Tangent6::zeros(),
            covariance: Matrix12::zeros(),
            stamp: 0.0,
            last_measured: f64::NEG_INFINITY,
            refused_in_a_row: 0,
        }
    }

    /// Advances to `stamp` and fuses `measurement` when there is one.
    pub fn step(&mut self, stamp: f64, measurement: Option<&PoseWithCovariance>) -> FilterOutput {
        let Some(pose) = self.pose else {
            return match measurement {
                Some(measured) => {
                    self.start(stamp, measured);
                    FilterOutput::Tracked(self.estimate())
                }
                None => FilterOutput::Lost,
            };
        };
        let dt = (stamp - self.stamp).max(0.0);
        let before = (self.twist, self.covariance);
        self.predict(pose, dt, 1.0);
        self.stamp = stamp;
        if let Some(measured) = measurement {
            // Quiet motion first; a manoeuvre gets more driving noise; what
            // neither explains is an outlier.
            if self.distance(measured) > MANOEUVRE_CHI2_6 {
                (self.twist, self.covariance) = before;
                self.predict(pose, dt, MANOEUVRE_NOISE_FACTOR);
                if self.distance(measured) > GATE_CHI2_6 {
                    (self.twist, self.covariance) = before;
                    self.predict(pose, dt, 1.0);
                }
            }
            if self.update(measured) {
                self.last_measured = stamp;
                self.refused_in_a_row = 0;
                return FilterOutput::Tracked(self.estimate());
            }
            self.refused_in_a_row += 1;
            if self.refused_in_a_row >= RESTART_AFTER_REFUSALS {
                self.start(stamp, measured);
                return FilterOutput::Tracked(self.estimate());
            }
        }
        if stamp - self.last_measured > self.params.timeout_secs {
            self.pose = None;
            return FilterOutput::Lost;
        }
        FilterOutput::Predicted(self.estimate())
    }

    fn start(&mut self, stamp: f64, measured: &PoseWithCovariance) {
        self.pose = Some(measured.pose);
        self.twist = Tangent6::zeros();
        self.covariance = Matrix12::zeros();
        self.covariance
            .fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&measured.covariance);
        // An unknown twist: a metre and a radian per second.
        for i in 6..12 {
            self.covariance[(i, i)] = 1.0;
        }
        self.stamp = stamp;
        self.last_measured = stamp;
        self.refused_in_a_row = 0;
    }

    fn estimate(&self) -> PoseWithCovariance {
        let covariance: Covariance6 = self.covariance.fixed_view::<6, 6>(0, 0).into();
        PoseWithCovariance::new(self.pose.unwrap_or_else(Pose::identity), covariance)
    }

    /// Predicts from `pose` (the state's pose before the step) over `dt`,
    /// the driving noise multiplied by `noise_factor`.
    fn predict(&mut self, pose: Pose, dt: f64, noise_factor: f64) {
        let noise = |index: usize| {
            noise_factor
                * if index % 6 < 3 {
                    self.params.translation_noise
                } else {
                    self.params.rotation_noise
                }
        };
        let mut transition = Matrix12::identity();
        let mut process = Matrix12::zeros();
        match self.params.model {
            MotionModel::ConstantPose => {
                self.twist = Tangent6::zeros();
                for i in 0..6 {
                    process[(i, i)] = noise(i) * dt;
                }
                // The twist block stays zero: no velocity in this model.
                for i in 6..12 {
                    transition[(i, i)] = 0.0;
                    self.covariance[(i, i)] = 0.0;
                }
            }
            MotionModel::ConstantVelocity => {
                for i in 0..6 {
                    transition[(i, i + 6)] = dt;
                    let q = noise(i);
                    process[(i, i)] = q * dt.powi(3) / 3.0;
                    process[(i, i + 6)] = q * dt.powi(2) / 2.0;
                    process[(i + 6, i)] = q * dt.powi(2) / 2.0;
                    process[(i + 6, i + 6)] = q * dt;
                }
            }
        }
        // The pose moves by the twist: t + v dt, exp(ω dt) R.
        let step = self.twist * dt;
        let moved = perturb(&pose, &step);
        self.pose = Some(moved);
        self.covariance = transition * self.covariance * transition.transpose() + process;
    }

    /// The squared Mahalanobis distance of a measurement from the prediction.
    fn distance(&self, measured: &PoseWithCovariance) -> f64 {
        let Some(pose) = self.pose else {
            return f64::INFINITY;
        };
        let innovation = pose_error(&measured.pose, &pose);
        let predicted: Covariance6 = self.covariance.fixed_view::<6, 6>(0, 0).into();
        (predicted + measured.covariance)
            .try_inverse()
            .map_or(f64::INFINITY, |inverse| {
                (innovation.transpose() * inverse * innovation)[(0, 0)]
            })
    }

    /// Fuses a measurement; false when it is refused by the gate.
    fn update(&mut self, measured: &PoseWithCovariance) -> bool {
        let Some(pose) = self.pose else {
            return false;
        };
        let innovation = pose_error(&measured.pose, &pose);
        let predicted: Covariance6 = self.covariance.fixed_view::<6, 6>(0, 0).into();
        let innovation_covariance = predicted + measured.covariance;
        let Some(inverse) = innovation_covariance.try_inverse() else {
            return false;
        };
        let distance = (innovation.transpose() * inverse * innovation)[(0, 0)];
        if !distance.is_finite() || distance > GATE_CHI2_6 {
            return false;
        }
        // K = P Hᵀ S⁻¹ with H = [I 0].
        let gain: SMatrix<f64, 12, 6> = self.covariance.fixed_view::<12, 6>(0, 0) * inverse;
        let correction: State12 = gain * innovation;
        let pose_correction = Tangent6::from_iterator(correction.rows(0, 6).iter().copied());
        self.pose = Some(perturb(&pose, &pose_correction));
        self.twist += Tangent6::from_iterator(correction.rows(6, 6).iter().copied());
        // Joseph form: (I − KH) P (I − KH)ᵀ + K R Kᵀ.
        let mut kh = Matrix12::zeros();
        kh.fixed_view_mut::<12, 6>(0, 0).copy_from(&gain);
        let keep = Matrix12::identity() - kh;
        self.covariance = keep * self.covariance * keep.transpose()
            + gain * measured.covariance * gain.transpose();
        true
    }

    /// The current twist estimate: linear (m/s) and angular (rad/s) velocity.
    pub fn twist(&self) -> (Vector3<f64>, Vector3<f64>) {
        (
            Vector3::new(self.twist[0], self.twist[1], self.twist[2]),
            Vector3::new(self.twist[3], self.twist[4], self.twist[5]),
        )
    }
}
