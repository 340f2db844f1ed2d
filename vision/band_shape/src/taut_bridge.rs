//! A hidden stretch of a taut band: between the two visible ends it runs
//! straight, except where it must go round a peg. The band keeps heading
//! the way it left each visible end, so a peg inside the corner those two
//! headings make (or one the straight chord would cut through) is wrapped:
//! the stretch is the outer convex chain of the two ends and those pegs'
//! circles. With no peg there, something the band cannot be seen round
//! pulls it (a gripper, a tool): a taut band runs straight from each
//! visible end until the two straights meet, so the hidden apex is where
//! the two headings cross (round the tool's tip when the kinematics give
//! it).

use nalgebra::{Point2, Vector2};

use crate::LoopPiece;

/// Spacing of the samples on a wrapped peg's circle, metres.
const ARC_SPACING_M: f64 = 0.5e-3;

/// A circle the band's centreline cannot enter: a peg's axis and the
/// peg's radius plus half the band's width.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Obstacle {
    pub centre: Point2<f64>,
    pub reach: f64,
}

/// A hidden stretch's two visible ends: where the band leaves the visible
/// part and where it comes back, with the band's heading at each (over a
/// few nodes), and the straight runs there as lines when both ends have one
/// (what a pulled apex is placed by).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ends {
    pub start: Point2<f64>,
    pub start_heading: Vector2<f64>,
    pub end: Point2<f64>,
    pub end_heading: Vector2<f64>,
    pub straight_runs: Option<(StraightRun, StraightRun)>,
}

/// A straight run of the band: a point on it and the way the band travels.
pub(crate) type StraightRun = (Point2<f64>, Vector2<f64>);

/// Least turn between the two straight runs for a hidden apex, radians:
/// below it the runs are one straight and the chord is the band.
const APEX_MIN_TURN_RAD: f64 = 0.14;
/// How near a peg's reach may come to a corner of the two headings and
/// still be what the band turns round there, metres: never a pull beside
/// a peg (the chain round a peg that turns nothing is the chord anyway).
const PEG_NEAR_CORNER_M: f64 = 3e-3;
/// Most difference between a gripper tip's distances from the two straight
/// runs for the band to be turning round it, metres.
const TIP_RUN_AGREEMENT_M: f64 = 2e-3;
/// Largest reach of a gripper tip the band turns round (a finger's radius
/// plus half the band's width), metres: a tip farther from both runs
/// hovers inside the pull.
const MAX_TIP_REACH_M: f64 = 10e-3;

/// The points strictly between the two ends of the taut path a
/// counter-clockwise band takes from `start` to `end`: round the
/// `obstacles` (pegs) it must wrap; with none, through the apex where the
/// two straight runs meet outward (a pull), rounded about a gripper tip of
/// `pullers` the runs are tangent to; without such runs, round the tips
/// outside the chord; else nothing (the chord).
pub(crate) fn taut_bridge(
    ends: Ends,
    obstacles: &[Obstacle],
    pullers: &[Obstacle],
) -> Vec<Point2<f64>> {
    let Ends {
        start,
        start_heading,
        end,
        end_heading,
        straight_runs,
    } = ends;
    let chord = end - start;
    let length = chord.norm();
    if length < 1e-9 {
        return Vec::new();
    }
    // Local frame: x along the chord, y to its left (the loop's inside).
    let x_axis = chord / length;
    let y_axis = Vector2::new(-x_axis.y, x_axis.x);
    let local = |p: Point2<f64>| Point2::new((p - start).dot(&x_axis), (p - start).dot(&y_axis));
    let global = |p: Point2<f64>| start + x_axis * p.x + y_axis * p.y;
    let far_end = Point2::new(length, 0.0);
    let corner = heading_corner(
        Point2::origin(),
        to_local_direction(start_heading, x_axis, y_axis),
        far_end,
        to_local_direction(end_heading, x_axis, y_axis),
    );
    // The straight runs in the chord's frame, and where they meet outward
    // when they turn enough.
    let local_runs = straight_runs.map(|((leaving_at, leaving), (arriving_at, arriving))| {
        (
            (
                local(leaving_at),
                to_local_direction(leaving, x_axis, y_axis).normalize(),
            ),
            (
                local(arriving_at),
                to_local_direction(arriving, x_axis, y_axis).normalize(),
            ),
        )
    });
    let apex = local_runs.and_then(|((leaving_at, leaving), (arriving_at, arriving))| {
        (leaving.angle(&arriving) >= APEX_MIN_TURN_RAD)
            .then(|| heading_corner(leaving_at, leaving, arriving_at, arriving))
            .flatten()
            .map(|apex| (apex, (leaving_at, leaving), (arriving_at, arriving)))
    });
    // A peg reaching into either corner is what turns the band there (a
    // peg whose top hides a short wrap leaves visible ends on its circle,
    // the peg's centre on the chord's inner side, the chord just clear of
    // it by the ends' own scatter).
    let reaches_corner = |peg: &Obstacle| {
        [corner, apex.map(|(apex, ..)| apex)]
            .iter()
            .flatten()
            .any(|corner| {
                distance_to_triangle(peg.centre, *corner, length) < peg.reach + PEG_NEAR_CORNER_M
            })
    };
    let pegs: Vec<Obstacle> = obstacles
        .iter()
        .map(|obstacle| Obstacle {
            centre: local(obstacle.centre),
            reach: obstacle.reach,
        })
        .filter(|peg| distance_to_chord(peg.centre, length) < peg.reach || reaches_corner(peg))
        .collect();
    // Tips holding the band outside the chord: it goes round them too.
    let holding: Vec<Obstacle> = pullers
        .iter()
        .map(|tip| Obstacle {
            centre: local(tip.centre),
            reach: tip.reach,
        })
        .filter(|tip| tip.centre.y < 0.0 && tip.centre.x > 0.0 && tip.centre.x < length)
        .collect();
    if !pegs.is_empty() {
        // The band turning clockwise here (a pull beside a peg makes the
        // peg a reflex corner): the peg pushes it in from outside, and it
        // passes the peg's inner side: the chain on the chord's inner side.
        let (leaving, arriving) = straight_runs.map_or(
            (start_heading, end_heading),
            |((_, leaving), (_, arriving))| (leaving, arriving),
        );
        let turn = leaving.perp(&arriving) / (leaving.norm() * arriving.norm()).max(1e-12);
        if turn < -APEX_MIN_TURN_RAD.sin() {
            let mirrored: Vec<Obstacle> = pegs
                .iter()
                .map(|peg| Obstacle {
                    centre: Point2::new(peg.centre.x, -peg.centre.y),
                    reach: peg.reach,
                })
                .collect();
            return outer_chain(&mirrored, length)
                .into_iter()
                .map(|p| global(Point2::new(p.x, -p.y)))
                .collect();
        }
        // A peg and a tip in one hidden stretch (a pull right beside a peg
        // hides one run whole): round both.
        let circles: Vec<Obstacle> = pegs.iter().chain(&holding).copied().collect();
        return outer_chain(&circles, length)
            .into_iter()
            .map(global)
            .collect();
    }
    // Nothing known wraps: a pull, its apex where the runs meet; a gripper
    // tip inside that corner, as far from both runs, is what the band turns
    // round (its reach is that distance: the runs are tangent to it).
    let Some((apex, (leaving_at, leaving), (arriving_at, arriving))) = apex else {
        // Runs too short to pin an apex: round a tip holding the band
        // outside the chord, as the kinematics place it.
        return outer_chain(&holding, length)
            .into_iter()
            .map(global)
            .collect();
    };
    let from_line = |point: Point2<f64>, through: Point2<f64>, direction: Vector2<f64>| {
        let offset = point - through;
        (offset.x * direction.y - offset.y * direction.x).abs()
    };
    let tip = pullers.iter().find_map(|tip| {
        let centre = local(tip.centre);
        if !inside_triangle(centre, apex, length) {
            return None;
        }
        let to_leaving = from_line(centre, leaving_at, leaving);
        let to_arriving = from_line(centre, arriving_at, arriving);
        let reach = 0.5 * (to_leaving + to_arriving);
        ((to_leaving - to_arriving).abs() <= TIP_RUN_AGREEMENT_M && reach <= MAX_TIP_REACH_M)
            .then_some(Obstacle { centre, reach })
    });
    match tip {
        Some(tip) => outer_chain(&[tip], length)
            .into_iter()
            .map(global)
            .collect(),
        None => vec![global(apex)],
    }
}

/// The outer convex chain from (0, 0) to (`length`, 0) round `circles`
/// (in the chord's frame), interior vertices only; empty when none bends it.
fn outer_chain(circles: &[Obstacle], length: f64) -> Vec<Point2<f64>> {
    let mut points = vec![Point2::new(0.0, 0.0), Point2::new(length, 0.0)];
    for circle in circles {
        let steps = (std::f64::consts::TAU * circle.reach / ARC_SPACING_M).ceil() as usize;
        for step in 0..steps {
            let angle = std::f64::consts::TAU * step as f64 / steps as f64;
            let sample = circle.centre + Vector2::new(angle.cos(), angle.sin()) * circle.reach;
            // Only the outer side between the two ends can bend the path.
            if sample.y < 0.0 && sample.x > 0.0 && sample.x < length {
                points.push(sample);
            }
        }
    }
    if points.len() == 2 {
        return Vec::new();
    }
    lower_chain(points)
}

fn to_local_direction(
    direction: Vector2<f64>,
    x_axis: Vector2<f64>,
    y_axis: Vector2<f64>,
) -> Vector2<f64> {
    Vector2::new(direction.dot(&x_axis), direction.dot(&y_axis))
}

/// Where the line leaving `start` along `start_heading` meets the line
/// arriving at `end` along `end_heading`, when that is ahead of both ends
/// and on the chord's outer (negative y) side.
fn heading_corner(
    start: Point2<f64>,
    start_heading: Vector2<f64>,
    end: Point2<f64>,
    end_heading: Vector2<f64>,
) -> Option<Point2<f64>> {
    // start + s·a = end − t·b  ⇒  s·a + t·b = end − start.
    let (a, b) = (start_heading, end_heading);
    let determinant = a.x * b.y - a.y * b.x;
    if determinant.abs() < 1e-9 {
        return None;
    }
    let rhs = end - start;
    let s = (rhs.x * b.y - rhs.y * b.x) / determinant;
    let t = (a.x * rhs.y - a.y * rhs.x) / determinant;
    let corner = start + a * s;
    // A corner far beyond the chord means nearly parallel headings: the
    // triangle would take in pegs the band never reached.
    let chord = (end - start).norm();
    (s > 0.0 && t > 0.0 && corner.y < 0.0 && -corner.y < chord).then_some(corner)
}

fn distance_to_chord(point: Point2<f64>, length: f64) -> f64 {
    let x = point.x.clamp(0.0, length);
    (point - Point2::new(x, 0.0)).norm()
}

/// How far `point` is from the triangle (0, 0), `corner`, (length, 0):
/// zero inside it.
fn distance_to_triangle(point: Point2<f64>, corner: Point2<f64>, length: f64) -> f64 {
    if inside_triangle(point, corner, length) {
        return 0.0;
    }
    let vertices = [Point2::new(0.0, 0.0), corner, Point2::new(length, 0.0)];
    (0..3)
        .map(|k| {
            LoopPiece::Segment {
                a: vertices[k],
                b: vertices[(k + 1) % 3],
            }
            .distance_to(&point)
        })
        .fold(f64::MAX, f64::min)
}

/// True when `point` is inside the triangle (0, 0), `corner`, (length, 0).
fn inside_triangle(point: Point2<f64>, corner: Point2<f64>, length: f64) -> bool {
    let vertices = [Point2::new(0.0, 0.0), corner, Point2::new(length, 0.0)];
    let side = |a: Point2<f64>, b: Point2<f64>| {
        (b.x - a.x) * (point.y - a.y) - (b.y - a.y) * (point.x - a.x)
    };
    let signs = [
        side(vertices[0], vertices[1]),
        side(vertices[1], vertices[2]),
        side(vertices[2], vertices[0]),
    ];
    signs.iter().all(|s| *s >= 0.0) || signs.iter().all(|s| *s <= 0.0)
}

/// The lower convex chain from the first point (0, 0) to the second
/// (length, 0), interior vertices only (Andrew's monotone chain).
fn lower_chain(mut points: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    points.sort_by(|a, b| a.x.total_cmp(&b.x));
    let mut chain: Vec<Point2<f64>> = Vec::with_capacity(points.len());
    for point in points {
        while chain.len() >= 2 {
            let (o, a) = (chain[chain.len() - 2], chain[chain.len() - 1]);
            let turn = (a.x - o.x) * (point.y - o.y) - (a.y - o.y) * (point.x - o.x);
            if turn <= 0.0 {
                chain.pop();
            } else {
                break;
            }
        }
        chain.push(point);
    }
    if chain.len() <= 2 {
        return Vec::new();
    }
    chain[1..chain.len() - 1].to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ends whose headings (short and over the straight runs) are the same.
    fn ends(
        start: Point2<f64>,
        start_heading: Vector2<f64>,
        end: Point2<f64>,
        end_heading: Vector2<f64>,
    ) -> Ends {
        Ends {
            start,
            start_heading,
            end,
            end_heading,
            straight_runs: Some(((start, start_heading), (end, end_heading))),
        }
    }

    #[test]
    fn a_clear_chord_stays_straight() {
        let bridge = taut_bridge(
            ends(
                Point2::new(0.0, 0.0),
                Vector2::new(1.0, 0.0),
                Point2::new(0.1, 0.0),
                Vector2::new(1.0, 0.0),
            ),
            &[Obstacle {
                centre: Point2::new(0.05, 0.03),
                reach: 0.007,
            }],
            &[],
        );
        assert!(bridge.is_empty());
    }

    #[test]
    fn a_hidden_corner_wraps_its_peg() {
        // A counter-clockwise band round a peg at the origin's corner,
        // travelling +x along y = −R, then turning to +y along x = +R.
        let reach = 0.007;
        let peg = Point2::new(0.0, 0.0);
        let start = Point2::new(-0.04, -reach);
        let end = Point2::new(reach, 0.04);
        let bridge = taut_bridge(
            ends(start, Vector2::new(1.0, 0.0), end, Vector2::new(0.0, 1.0)),
            &[Obstacle { centre: peg, reach }],
            &[],
        );
        assert!(!bridge.is_empty());
        // Every bridge point lies on the peg's circle or on the two legs.
        for point in &bridge {
            let on_circle = ((point - peg).norm() - reach).abs() < 1e-4;
            let on_leg = (point.y + reach).abs() < 1e-6 || (point.x - reach).abs() < 1e-6;
            assert!(on_circle || on_leg, "{point:?}");
        }
        // The corner itself is wrapped: some point lies at 45° outward.
        let diagonal = peg + Vector2::new(1.0, -1.0).normalize() * reach;
        assert!(bridge.iter().any(|p| (p - diagonal).norm() < 1e-3));
    }

    #[test]
    fn a_hidden_apex_without_a_peg_is_where_the_two_runs_meet() {
        // A band pulled outward (−y) by a tool at (0.05, −0.03): the runs
        // head down into the tool and come back up out of it.
        let apex = Point2::new(0.05, -0.03);
        let start = Point2::new(0.0, 0.0);
        let end = Point2::new(0.1, 0.0);
        let bridge = taut_bridge(ends(start, apex - start, end, end - apex), &[], &[]);
        assert_eq!(bridge.len(), 1);
        assert!((bridge[0] - apex).norm() < 1e-9, "{bridge:?}");
        // Without straight runs to pin it (ends on curves): the chord.
        let unpinned = Ends {
            straight_runs: None,
            ..ends(start, apex - start, end, end - apex)
        };
        assert!(taut_bridge(unpinned, &[], &[]).is_empty());
        // Runs that turn less than the apex's least turn are one straight.
        let slight = Point2::new(0.05, -0.002);
        let straight = taut_bridge(ends(start, slight - start, end, end - slight), &[], &[]);
        assert!(straight.is_empty());
    }

    #[test]
    fn a_gripper_tip_the_runs_are_tangent_to_rounds_the_apex() {
        // Runs tangent to a 4 mm circle about (0.05, −0.02), meeting below.
        let tip: Point2<f64> = Point2::new(0.05, -0.02);
        let reach: f64 = 0.004;
        let start = Point2::new(0.0, 0.0);
        let end = Point2::new(0.1, 0.0);
        // The tangent from the start to the circle's outer (lower) side.
        let to_tip = tip - start;
        let half = (reach / to_tip.norm()).asin();
        let rotate = |v: Vector2<f64>, a: f64| {
            Vector2::new(v.x * a.cos() - v.y * a.sin(), v.x * a.sin() + v.y * a.cos())
        };
        let leaving = rotate(to_tip.normalize(), -half);
        let arriving = Vector2::new(leaving.x, -leaving.y);
        // Tips inside the corner the runs are not tangent to: off the
        // bisector, and on it but far inside the pull.
        let hovering = [Point2::new(0.04, -0.01), Point2::new(0.05, -0.002)]
            .map(|centre| Obstacle { centre, reach: 0.0 });
        let pulling = Obstacle {
            centre: tip,
            reach: 0.0,
        };
        let runs = ends(start, leaving, end, arriving);
        // A tip the runs are not tangent to does not bend them.
        let sharp = taut_bridge(runs, &[], &hovering);
        assert_eq!(sharp.len(), 1);
        let rounded = taut_bridge(runs, &[], &[pulling]);
        assert!(rounded.len() > 3);
        for point in &rounded {
            assert!(((point - tip).norm() - reach).abs() < 1e-4, "{point:?}");
        }
        let lowest = rounded.iter().map(|p| p.y).fold(f64::MAX, f64::min);
        assert!((lowest - (tip.y - reach)).abs() < 1e-4);
        assert!(sharp[0].y < lowest);
    }

    #[test]
    fn a_tip_holding_the_band_is_wrapped_where_no_runs_pin_the_apex() {
        let tip = Obstacle {
            centre: Point2::new(0.05, -0.02),
            reach: 0.002,
        };
        let unpinned = Ends {
            straight_runs: None,
            ..ends(
                Point2::new(0.0, 0.0),
                Vector2::new(1.0, 0.0),
                Point2::new(0.1, 0.0),
                Vector2::new(1.0, 0.0),
            )
        };
        let bridge = taut_bridge(unpinned, &[], &[tip]);
        assert!(!bridge.is_empty());
        let lowest = bridge.iter().map(|p| p.y).fold(f64::MAX, f64::min);
        assert!((lowest - (tip.centre.y - tip.reach)).abs() < 1e-4);
        // A tip inside the loop pulls nothing.
        let inside = Obstacle {
            centre: Point2::new(0.05, 0.02),
            reach: 0.002,
        };
        assert!(taut_bridge(unpinned, &[], &[inside]).is_empty());
    }

    #[test]
    fn a_reflex_peg_in_a_hidden_stretch_is_passed_on_its_inner_side() {
        // The band turns clockwise (right) here: the peg, its centre just
        // inside the chord, pushes it in; it passes over the peg's top.
        let reach = 0.007;
        let peg = Point2::new(0.05, 0.0025);
        let bridge = taut_bridge(
            ends(
                Point2::new(0.0, 0.0),
                Vector2::new(1.0, 0.4),
                Point2::new(0.1, 0.0),
                Vector2::new(1.0, -0.4),
            ),
            &[Obstacle { centre: peg, reach }],
            &[],
        );
        assert!(!bridge.is_empty());
        let highest = bridge.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        assert!((highest - (peg.y + reach)).abs() < 1e-4, "{bridge:?}");
    }
}
