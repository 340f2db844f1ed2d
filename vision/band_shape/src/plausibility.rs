//! Where a band can be: on its board, round at least one of its pegs, never
//! through one. A band-coloured loop that fails any of these is something
//! else (clutter beside the board, a tool's rubber pad, a drawn ring) and is
//! never reported as the band.

use rig::BandSpec;

use crate::pegs::{pegs_inside, pegs_touched};
use crate::ClosedLoop;

/// A loop may stray this far outside the board's markers and pegs, metres
/// (a tool pulling the band outward stays on the board; clutter beside it
/// lies tens of centimetres away).
const MAX_OFF_BOARD_M: f64 = 0.02;
/// A centreline point deeper inside a peg than this is through it, metres
/// (a band wrapping a peg lies at the peg's radius plus half its width).
const THROUGH_PEG_DEPTH_M: f64 = 1e-3;
/// Tolerance of "touches a peg", metres.
const TOUCH_TOLERANCE_M: f64 = 1.5e-3;

/// What a loop is checked for against the pegs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PegCheck {
    /// It goes round at least one (a rough loop, to start following from).
    Around,
    /// And it passes through none (the band's measured centreline).
    AroundNotThrough,
}

/// Why `centreline` cannot be the band, or `None` when it can.
pub fn implausible_band(
    centreline: &ClosedLoop,
    band: &BandSpec,
    pegs: PegCheck,
) -> Option<String> {
    if let Some((point, outside)) = centreline
        .points_in_board
        .iter()
        .map(|point| (point, band.board_area.distance_outside(point)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|(_, outside)| *outside > MAX_OFF_BOARD_M)
    {
        return Some(format!(
            "the band-coloured loop reaches ({:.0}, {:.0}) mm, {:.0} mm outside the band board",
            1e3 * point.x,
            1e3 * point.y,
            1e3 * outside
        ));
    }
    let length_m = centreline.length_m();
    let (shortest, longest) = band.length_range_m;
    if length_m < shortest || length_m > longest {
        return Some(format!(
            "the band-coloured loop is {:.0} mm long; the band's centreline is {:.0}–{:.0} mm ([band] length)",
            1e3 * length_m,
            1e3 * shortest,
            1e3 * longest
        ));
    }
    if let Some(peg) = band.pegs.iter().find(|peg| {
        pegs == PegCheck::AroundNotThrough
            && centreline.distance_to(&peg.centre_in_board) < peg.radius_m - THROUGH_PEG_DEPTH_M
    }) {
        return Some(format!(
            "the band-coloured loop passes through peg {:?}",
            peg.name
        ));
    }
    if !band.pegs.is_empty()
        && pegs_inside(centreline, &band.pegs).is_empty()
        && pegs_touched(centreline, &band.pegs, band.width_m, TOUCH_TOLERANCE_M).is_empty()
    {
        return Some("the band-coloured loop goes round no peg".into());
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use rig::{BoardArea, Peg};

    fn band() -> BandSpec {
        let peg = |name: &str, x: f64, y: f64| Peg {
            name: name.into(),
            centre_in_board: Point2::new(x, y),
            radius_m: 0.005,
            height_m: 0.03,
        };
        BandSpec {
            board: 0,
            camera: 0,
            height_m: 0.01,
            width_m: 0.004,
            colour: Vec::new(),
            pegs: vec![peg("A", 0.08, 0.08), peg("B", -0.08, 0.08)],
            target: None,
            board_area: BoardArea {
                min_in_board: Point2::new(-0.22, -0.22),
                max_in_board: Point2::new(0.22, 0.22),
            },
            length_range_m: (0.04, 0.6),
        }
    }

    fn circle(centre: (f64, f64), radius: f64) -> ClosedLoop {
        ClosedLoop::counter_clockwise(
            (0..64)
                .map(|k| {
                    let angle = k as f64 / 64.0 * std::f64::consts::TAU;
                    Point2::new(
                        centre.0 + radius * angle.cos(),
                        centre.1 + radius * angle.sin(),
                    )
                })
                .collect(),
        )
    }

    #[test]
    fn a_loop_round_a_peg_on_the_board_can_be_the_band() {
        assert_eq!(
            implausible_band(
                &circle((0.08, 0.08), 0.007),
                &band(),
                PegCheck::AroundNotThrough
            ),
            None
        );
        // Round both pegs.
        assert_eq!(
            implausible_band(
                &circle((0.0, 0.08), 0.09),
                &band(),
                PegCheck::AroundNotThrough
            ),
            None
        );
    }

    #[test]
    fn a_loop_off_the_board_a_loop_round_no_peg_and_one_through_a_peg_cannot() {
        let off = implausible_band(&circle((0.40, 0.0), 0.02), &band(), PegCheck::Around).unwrap();
        assert!(off.contains("outside the band board"), "{off}");
        let empty =
            implausible_band(&circle((0.0, -0.1), 0.02), &band(), PegCheck::Around).unwrap();
        assert!(empty.contains("round no peg"), "{empty}");
        let crossing = circle((0.08, 0.10), 0.02);
        let through = implausible_band(&crossing, &band(), PegCheck::AroundNotThrough).unwrap();
        assert!(through.contains("through peg \"A\""), "{through}");
        let long = implausible_band(&circle((0.0, 0.08), 0.12), &band(), PegCheck::Around).unwrap();
        assert!(long.contains("[band] length"), "{long}");
        // A rough ring to follow from may cut a peg's corner.
        assert_eq!(implausible_band(&crossing, &band(), PegCheck::Around), None);
    }
}
