/// Why a calibration gave no result.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibError {
    /// Too little data to say anything.
    #[error("{what}: {found} usable, {needed} needed")]
    TooFewViews {
        what: String,
        found: usize,
        needed: usize,
    },
    /// A marker was never seen together with the rest.
    #[error("marker {id} is never seen together with another marker of the target")]
    MarkerNotConnected { id: u32 },
    /// The optimisation did not reach a solution.
    #[error("bundle adjustment did not converge: {reason}")]
    NotConverged { reason: String },
}
