//! A hidden stretch of a taut band: between the two visible ends it runs
//! straight, except where it must go round a peg. The band keeps heading
//! the way it left each visible end, so a peg inside the corner those two
//! headings make (or one the straight chord would cut through) is wrapped:
//! the stretch is the outer convex chain of the two ends and those pegs'
//! circles.

use nalgebra::{Point2, Vector2};

/// Spacing of the samples on a wrapped peg's circle, metres.
const ARC_SPACING_M: f64 = 0.5e-3;

/// A circle the band's centreline cannot enter: a peg's axis and the
/// peg's radius plus half the band's width.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Obstacle {
    pub centre: Point2<f64>,
    pub reach: f64,
}

/// The points strictly between `start` and `end` of the taut path a
/// counter-clockwise band takes from `start` (leaving along
/// `start_heading`) to `end` (arriving along `end_heading`), outside the
/// `obstacles` it must wrap. Empty when the chord is clear.
pub(crate) fn taut_bridge(
    start: Point2<f64>,
    start_heading: Vector2<f64>,
    end: Point2<f64>,
    end_heading: Vector2<f64>,
    obstacles: &[Obstacle],
) -> Vec<Point2<f64>> {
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
    let corner = heading_corner(
        Point2::origin(),
        to_local_direction(start_heading, x_axis, y_axis),
        Point2::new(length, 0.0),
        to_local_direction(end_heading, x_axis, y_axis),
    );
    let mut points = vec![Point2::new(0.0, 0.0), Point2::new(length, 0.0)];
    for obstacle in obstacles {
        let centre = local(obstacle.centre);
        let cuts_chord = distance_to_chord(centre, length) < obstacle.reach;
        let in_corner = corner.is_some_and(|corner| inside_triangle(centre, corner, length));
        if !(cuts_chord || in_corner) {
            continue;
        }
        let steps = (std::f64::consts::TAU * obstacle.reach / ARC_SPACING_M).ceil() as usize;
        for step in 0..steps {
            let angle = std::f64::consts::TAU * step as f64 / steps as f64;
            let sample = centre + Vector2::new(angle.cos(), angle.sin()) * obstacle.reach;
            // Only the outer side between the two ends can bend the path.
            if sample.y < 0.0 && sample.x > 0.0 && sample.x < length {
                points.push(sample);
            }
        }
    }
    if points.len() == 2 {
        return Vec::new();
    }
    lower_chain(points).into_iter().map(global).collect()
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

    #[test]
    fn a_clear_chord_stays_straight() {
        let bridge = taut_bridge(
            Point2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Point2::new(0.1, 0.0),
            Vector2::new(1.0, 0.0),
            &[Obstacle {
                centre: Point2::new(0.05, 0.03),
                reach: 0.007,
            }],
        );
        assert!(bridge.is_empty());
    }

    #[test]
    fn a_hidden_corner_wraps_its_peg() {
        // A counter-clockwise band round a peg at the origin's corner: it
        // comes down the right leg heading −y... here: travelling +x along
        // y = −R, then turning to +y along x = +R.
        let reach = 0.007;
        let peg = Point2::new(0.0, 0.0);
        let start = Point2::new(-0.04, -reach);
        let end = Point2::new(reach, 0.04);
        let bridge = taut_bridge(
            start,
            Vector2::new(1.0, 0.0),
            end,
            Vector2::new(0.0, 1.0),
            &[Obstacle { centre: peg, reach }],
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
}
