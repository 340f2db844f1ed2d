//! The convention sanity check: with the right conventions, every view gives
//! nearly the same target transform (`base_from_target` eye-in-hand,
//! `flange_from_target` eye-to-hand). When they spread widely, the check
//! tries the usual mistakes — robot poses given as `flange_from_base`, target
//! poses as `target_from_camera`, the setup swapped — and names the one that
//! makes the views agree.
//!
//! Several mistakes give the same equations: the setups differ only by the
//! robot pose's inversion, and `hand · X · C = Y` also reads
//! `C⁻¹ · X⁻¹ · hand⁻¹ = Y⁻¹`, so inverted robot poses and inverted target
//! poses both fit, with the two solved transforms trading places. The
//! readings are told apart by what a real cell looks like: the target lies
//! in front of the camera (`camera_from_target` has z > 0), and the
//! transform fixed to the flange is the short one (a mount of centimetres,
//! against one across the cell). Only when those cannot decide are the
//! equally consistent readings listed together.

use geometry::Pose;

use super::averaging::PoseSpread;
use super::closed_form::{motions, parent_from_target, solve_parent_from_camera, HandEyeMethod};
use super::error::HandEyeError;
use super::Mounting;

/// Target transforms spreading less than this (and [`SUSPECT_ROTATION_RAD`])
/// are consistent: a camera a metre away with 0.1°-class poses scatters by
/// millimetres.
const SUSPECT_TRANSLATION_M: f64 = 0.01;
const SUSPECT_ROTATION_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;
/// Beyond this spread (or [`UNTRUSTED_ROTATION_RAD`]) no calibration is
/// written, whatever the cause.
const UNTRUSTED_TRANSLATION_M: f64 = 0.05;
const UNTRUSTED_ROTATION_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// Another convention explains the data only if it shrinks the spread at
/// least this much (noise alone never does).
const EXPLAINING_IMPROVEMENT: f64 = 5.0;

/// One reading of the equations: which inputs are inverted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Reading {
    hand_inverted: bool,
    target_inverted: bool,
}

/// What one reading gives.
struct Outcome {
    reading: Reading,
    parent_from_camera: Pose,
    parent_from_target: Pose,
    spread: PoseSpread,
    /// Fraction of views whose (reread) target pose has the target in front
    /// of the camera.
    in_front: f64,
}

/// What the user may have got wrong, for one reading of the equations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mistake {
    RobotInverted,
    SetupSwapped,
    TargetInverted,
    RobotAndTargetInverted,
    SetupSwappedAndTargetInverted,
}

impl Mistake {
    /// The readings each mistake produces.
    fn of(reading: Reading) -> &'static [Mistake] {
        match (reading.hand_inverted, reading.target_inverted) {
            (true, false) => &[Mistake::RobotInverted, Mistake::SetupSwapped],
            (false, true) => &[Mistake::TargetInverted],
            (true, true) => &[
                Mistake::RobotAndTargetInverted,
                Mistake::SetupSwappedAndTargetInverted,
            ],
            (false, false) => &[],
        }
    }

    fn swaps_setup(self) -> bool {
        matches!(
            self,
            Mistake::SetupSwapped | Mistake::SetupSwappedAndTargetInverted
        )
    }

    fn describe(self, declared: Mounting) -> String {
        let other = declared.other().contract_name();
        let swap = format!(
            "the setup looks like {other}, not {}",
            declared.contract_name()
        );
        match self {
            Mistake::RobotInverted => {
                "robot poses look like flange_from_base, not base_from_flange: inverted".to_string()
            }
            Mistake::SetupSwapped => format!("{swap}: solved as {other}"),
            Mistake::TargetInverted => {
                "target poses look like target_from_camera, not camera_from_target: inverted"
                    .to_string()
            }
            Mistake::RobotAndTargetInverted => "robot poses look like flange_from_base and target \
                 poses like target_from_camera: both inverted"
                .to_string(),
            Mistake::SetupSwappedAndTargetInverted => format!(
                "{swap}, and target poses look like target_from_camera: solved as {other} with \
                 the target poses inverted"
            ),
        }
    }
}

/// A mistake that makes the views agree, judged against a real cell.
struct Explanation {
    text: String,
    /// The target transform whose spread is quoted.
    spread_of: String,
    spread: PoseSpread,
    /// Target in front of the camera and the flange-fixed transform short.
    plausible: bool,
    keeps_setup: bool,
}

fn explain(declared: Mounting, mistake: Mistake, outcome: &Outcome) -> Explanation {
    let mounting = if mistake.swaps_setup() {
        declared.other()
    } else {
        declared
    };
    let (on_flange, on_base) = match mounting {
        Mounting::EyeInHand => (&outcome.parent_from_camera, &outcome.parent_from_target),
        Mounting::EyeToHand => (&outcome.parent_from_target, &outcome.parent_from_camera),
    };
    let short_mount = on_flange.translation.vector.norm() <= on_base.translation.vector.norm();
    Explanation {
        text: mistake.describe(declared),
        spread_of: format!("{}_from_target", mounting.target_parent()),
        spread: outcome.spread,
        plausible: short_mount && outcome.in_front > 0.5,
        keeps_setup: !mistake.swaps_setup(),
    }
}

/// The spread in units of the suspicion thresholds, one number to compare.
fn score(spread: &PoseSpread) -> f64 {
    spread.translation_m / SUSPECT_TRANSLATION_M + spread.rotation_rad / SUSPECT_ROTATION_RAD
}

fn is_consistent(spread: &PoseSpread) -> bool {
    spread.translation_m <= SUSPECT_TRANSLATION_M && spread.rotation_rad <= SUSPECT_ROTATION_RAD
}

/// Park–Martin under one reading: fast, and as good as any closed form for
/// telling agreement from disagreement.
fn solve_reading(
    mounting: Mounting,
    base_from_flange: &[Pose],
    camera_from_target: &[Pose],
    reading: Reading,
) -> Option<Outcome> {
    let hands: Vec<Pose> = base_from_flange
        .iter()
        .map(|pose| {
            let hand = mounting.hand(pose);
            if reading.hand_inverted {
                hand.inverse()
            } else {
                hand
            }
        })
        .collect();
    let cameras: Vec<Pose> = camera_from_target
        .iter()
        .map(|pose| {
            if reading.target_inverted {
                pose.inverse()
            } else {
                *pose
            }
        })
        .collect();
    let parent_from_camera =
        solve_parent_from_camera(HandEyeMethod::ParkMartin, &motions(&hands, &cameras))?;
    let (parent_from_target, spread) = parent_from_target(&hands, &parent_from_camera, &cameras)?;
    let in_front = cameras
        .iter()
        .filter(|pose| pose.translation.vector.z > 0.0)
        .count() as f64
        / cameras.len().max(1) as f64;
    Some(Outcome {
        reading,
        parent_from_camera,
        parent_from_target,
        spread,
        in_front,
    })
}

/// Checks that the views agree under the declared conventions. Returns a
/// warning when they agree only loosely, an error when another convention
/// makes them agree (naming it) or when none does and the spread is too large
/// to trust.
pub(crate) fn check_consistency(
    mounting: Mounting,
    base_from_flange: &[Pose],
    camera_from_target: &[Pose],
) -> Result<Option<String>, HandEyeError> {
    let declared_reading = Reading {
        hand_inverted: false,
        target_inverted: false,
    };
    let what = format!("{}_from_target", mounting.target_parent());
    let Some(declared) = solve_reading(
        mounting,
        base_from_flange,
        camera_from_target,
        declared_reading,
    ) else {
        return Ok(None);
    };
    if is_consistent(&declared.spread) {
        return Ok(None);
    }
    let mut explanations: Vec<Explanation> = [(true, false), (false, true), (true, true)]
        .iter()
        .filter_map(|&(hand_inverted, target_inverted)| {
            let reading = Reading {
                hand_inverted,
                target_inverted,
            };
            solve_reading(mounting, base_from_flange, camera_from_target, reading)
        })
        .filter(|outcome| {
            is_consistent(&outcome.spread)
                && score(&outcome.spread) * EXPLAINING_IMPROVEMENT <= score(&declared.spread)
        })
        .flat_map(|outcome| {
            Mistake::of(outcome.reading)
                .iter()
                .map(|mistake| explain(mounting, *mistake, &outcome))
                .collect::<Vec<_>>()
        })
        .collect();
    // A real cell first; then the declared setup (the mounting is rarely in
    // doubt, pose conventions often are); then the tighter agreement.
    explanations.sort_by(|a, b| {
        b.plausible
            .cmp(&a.plausible)
            .then(b.keeps_setup.cmp(&a.keeps_setup))
            .then(score(&a.spread).total_cmp(&score(&b.spread)))
    });
    if let Some((first, others)) = explanations.split_first() {
        let mut diagnosis = format!(
            "{}, the spread of {} drops from {} to {}",
            first.text,
            first.spread_of,
            declared.spread.describe(),
            first.spread.describe()
        );
        for other in others
            .iter()
            .filter(|other| other.plausible == first.plausible)
        {
            diagnosis.push_str(&format!(
                " (as consistent, and these poses cannot tell them apart: {}, the spread of {} \
                 drops to {})",
                other.text,
                other.spread_of,
                other.spread.describe()
            ));
        }
        return Err(HandEyeError::ConventionMismatch { diagnosis });
    }
    let spread = declared.spread;
    if spread.translation_m > UNTRUSTED_TRANSLATION_M
        || spread.rotation_rad > UNTRUSTED_ROTATION_RAD
    {
        return Err(HandEyeError::InconsistentPoses {
            what,
            translation_mm: spread.translation_m * 1e3,
            rotation_deg: spread.rotation_rad.to_degrees(),
        });
    }
    Ok(Some(format!(
        "{what} spreads over {} across the views (closed form): check the synchronisation of \
         robot and target poses",
        spread.describe()
    )))
}
