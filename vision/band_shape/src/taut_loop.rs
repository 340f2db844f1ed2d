//! The loop a taut band makes round pegs taken in a cyclic order: tangent
//! segments between consecutive pegs and arcs round each. A peg at a convex
//! corner of the order sits inside the band; one at a reflex corner pushes
//! the band in from outside.

use nalgebra::{Point2, Vector2};

use crate::ClosedLoop;

/// Largest spacing of the loop's points along the arcs, metres.
const ARC_SPACING_M: f64 = 0.5e-3;

/// Why no taut loop exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TautLoopError {
    #[error("a taut loop needs at least one peg")]
    NoPegs,
    #[error(
        "pegs {first} and {second} of the loop are too close for the band to pass between them"
    )]
    PegsTooClose { first: usize, second: usize },
}

/// The centreline of a band of width `width_m` stretched round circles
/// (`centre`, `radius`) in the given cyclic order; counter-clockwise.
pub fn taut_loop(
    circles: &[(Point2<f64>, f64)],
    width_m: f64,
) -> Result<ClosedLoop, TautLoopError> {
    if circles.is_empty() {
        return Err(TautLoopError::NoPegs);
    }
    let mut order: Vec<(Point2<f64>, f64)> = circles.to_vec();
    if polygon_area(&order) < 0.0 {
        order.reverse();
    }
    let n = order.len();
    // The centreline runs half a width off each peg's surface.
    let radii: Vec<f64> = order
        .iter()
        .map(|(_, radius)| radius + 0.5 * width_m)
        .collect();
    let sides: Vec<f64> = (0..n)
        .map(|i| {
            if n < 3 {
                return 1.0;
            }
            let previous = order[(i + n - 1) % n].0;
            let next = order[(i + 1) % n].0;
            let here = order[i].0;
            let turn = cross(&(here - previous), &(next - here));
            if turn >= 0.0 {
                1.0
            } else {
                -1.0
            }
        })
        .collect();
    if n == 1 {
        return Ok(ClosedLoop::counter_clockwise(arc(
            order[0].0,
            radii[0],
            0.0,
            std::f64::consts::TAU,
            1.0,
        )));
    }
    // Tangent points: leaving circle i and arriving at circle i + 1.
    let mut leave = Vec::with_capacity(n);
    let mut arrive = Vec::with_capacity(n);
    for i in 0..n {
        let j = (i + 1) % n;
        let difference = order[j].0 - order[i].0;
        let distance = difference.norm();
        let offset = sides[j] * radii[j] - sides[i] * radii[i];
        if distance <= offset.abs() + 1e-12 {
            return Err(TautLoopError::PegsTooClose {
                first: i,
                second: j,
            });
        }
        let heading = difference.y.atan2(difference.x) - (offset / distance).asin();
        let direction = Vector2::new(heading.cos(), heading.sin());
        let left = Vector2::new(-direction.y, direction.x);
        leave.push(order[i].0 - left * (sides[i] * radii[i]));
        arrive.push(order[j].0 - left * (sides[j] * radii[j]));
    }
    let mut points = Vec::new();
    for i in 0..n {
        // Round circle i from where the band arrives to where it leaves.
        let centre = order[i].0;
        let incoming = arrive[(i + n - 1) % n] - centre;
        let outgoing = leave[i] - centre;
        let start = incoming.y.atan2(incoming.x);
        let mut sweep = outgoing.y.atan2(outgoing.x) - start;
        if sides[i] > 0.0 {
            while sweep < 0.0 {
                sweep += std::f64::consts::TAU;
            }
        } else {
            while sweep > 0.0 {
                sweep -= std::f64::consts::TAU;
            }
        }
        points.extend(arc(centre, radii[i], start, sweep.abs(), sides[i]));
        points.push(leave[i]);
    }
    Ok(ClosedLoop::counter_clockwise(points))
}

/// Points on a circle from angle `start` over `sweep` (≥ 0) in direction
/// `sense` (+1 counter-clockwise), the end excluded.
fn arc(centre: Point2<f64>, radius: f64, start: f64, sweep: f64, sense: f64) -> Vec<Point2<f64>> {
    let steps = ((sweep * radius) / ARC_SPACING_M).ceil().max(1.0) as usize;
    (0..steps)
        .map(|step| {
            let angle = start + sense * sweep * step as f64 / steps as f64;
            centre + Vector2::new(angle.cos(), angle.sin()) * radius
        })
        .collect()
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn polygon_area(circles: &[(Point2<f64>, f64)]) -> f64 {
    let n = circles.len();
    (0..n)
        .map(|i| cross(&circles[i].0.coords, &circles[(i + 1) % n].0.coords))
        .sum::<f64>()
        * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_round_two_pegs_is_a_stadium() {
        let pegs = [
            (Point2::new(0.08, 0.0), 0.005),
            (Point2::new(-0.08, 0.0), 0.005),
        ];
        let loop_ = taut_loop(&pegs, 0.004).expect("loop");
        let radius = 0.005 + 0.002;
        let expected = 2.0 * 0.16 + std::f64::consts::TAU * radius;
        assert!(
            (loop_.length_m() - expected).abs() < 1e-5,
            "{} vs {expected}",
            loop_.length_m()
        );
        for point in &loop_.points_in_board {
            let to_axis = if point.x.abs() <= 0.08 {
                point.y.abs()
            } else {
                (point - Point2::new(0.08f64.copysign(point.x), 0.0)).norm()
            };
            assert!((to_axis - radius).abs() < 1e-9);
        }
        assert!(loop_.signed_area_m2() > 0.0);
    }

    #[test]
    fn a_reflex_peg_pushes_the_band_in_from_outside() {
        // A square of pegs with one pushed towards the centre: that peg is
        // outside the band, the others inside.
        let pegs = [
            (Point2::new(0.1, 0.1), 0.005),
            (Point2::new(-0.1, 0.1), 0.005),
            (Point2::new(-0.1, -0.1), 0.005),
            (Point2::new(0.0, 0.0), 0.005),
            (Point2::new(0.1, -0.1), 0.005),
        ];
        let loop_ = taut_loop(&pegs, 0.004).expect("loop");
        assert!(
            !loop_.contains(&Point2::new(0.0, 0.0)),
            "the pushed peg is outside"
        );
        for (centre, _) in &pegs[..3] {
            assert!(loop_.contains(centre));
        }
        for (centre, radius) in &pegs {
            let distance = loop_.distance_to(centre);
            // Chords of the 0.5 mm arc sampling sag by s²/8R ≈ 4.5 µm.
            assert!((distance - (radius + 0.002)).abs() < 5e-6, "{distance}");
        }
    }

    #[test]
    fn refuses_overlapping_pegs_and_no_pegs() {
        assert_eq!(taut_loop(&[], 0.004), Err(TautLoopError::NoPegs));
        let touching = [
            (Point2::new(0.0, 0.0), 0.01),
            (Point2::new(0.001, 0.0), 0.001),
        ];
        assert!(matches!(
            taut_loop(&touching, 0.004),
            Err(TautLoopError::PegsTooClose { .. })
        ));
    }
}
