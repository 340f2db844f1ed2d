//! Robust weights for reprojection residuals (iteratively reweighted least
//! squares) and the noise scale they are measured in.

/// 95 % of the norms of 2-D Gaussian residuals lie below 2.45 σ (√χ²₂(0.95)):
/// clean corners keep weight one under Huber.
const HUBER_THRESHOLD: f64 = 2.45;
/// Cauchy's scale, the same 2.45 σ: a corner at 2.45 σ keeps half its weight.
const CAUCHY_SCALE: f64 = 2.45;
/// The median norm of a 2-D residual with unit σ per coordinate, √(2 ln 2):
/// dividing the median pixel residual by it estimates σ robustly.
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_7;

/// How large reprojection residuals are down-weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobustLoss {
    /// Quadratic up to 2.45 σ, linear beyond: efficient on clean data.
    #[default]
    Huber,
    /// Logarithmic: stronger against gross outliers, a little less efficient.
    Cauchy,
}

impl RobustLoss {
    /// The IRLS weight of a residual of `normalised` σ.
    pub(crate) fn weight(self, normalised: f64) -> f64 {
        match self {
            RobustLoss::Huber if normalised <= HUBER_THRESHOLD => 1.0,
            RobustLoss::Huber => HUBER_THRESHOLD / normalised,
            RobustLoss::Cauchy => 1.0 / (1.0 + (normalised / CAUCHY_SCALE).powi(2)),
        }
    }
}

/// σ per coordinate from the median norm of 2-D residuals, or `None` without
/// residuals.
pub(crate) fn median_sigma(mut norms: Vec<f64>) -> Option<f64> {
    if norms.is_empty() {
        return None;
    }
    norms.sort_by(f64::total_cmp);
    let middle = norms.len() / 2;
    let median = if norms.len().is_multiple_of(2) {
        0.5 * (norms[middle - 1] + norms[middle])
    } else {
        norms[middle]
    };
    Some(median / RAYLEIGH_MEDIAN)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn median_sigma_recovers_the_noise_of_2d_residuals() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let noise = Normal::new(0.0, 0.3).expect("normal");
        let norms: Vec<f64> = (0..20_000)
            .map(|_| f64::hypot(noise.sample(&mut rng), noise.sample(&mut rng)))
            .collect();
        let sigma = median_sigma(norms).expect("residuals");
        assert!((sigma - 0.3).abs() < 0.006, "σ {sigma}");
    }

    #[test]
    fn weights_are_one_for_small_and_fall_for_large_residuals() {
        assert_eq!(RobustLoss::Huber.weight(1.0), 1.0);
        assert!((RobustLoss::Huber.weight(4.9) - 0.5).abs() < 1e-12);
        assert!((RobustLoss::Cauchy.weight(2.45) - 0.5).abs() < 1e-12);
    }
}
