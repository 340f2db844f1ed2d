//! Which pegs a band loop encloses and which it touches.

use rig::Peg;

use crate::ClosedLoop;

/// Names of the pegs whose centre lies inside the loop.
pub fn pegs_inside(band: &ClosedLoop, pegs: &[Peg]) -> Vec<String> {
    pegs.iter()
        .filter(|peg| band.contains(&peg.centre_in_board))
        .map(|peg| peg.name.clone())
        .collect()
}

/// Names of the pegs the band touches — its centreline within the peg's
/// radius plus half the band's width plus `tolerance_m` of the peg's centre —
/// in the cyclic order the band meets them (from the loop's first point).
pub fn pegs_touched(
    band: &ClosedLoop,
    pegs: &[Peg],
    width_m: f64,
    tolerance_m: f64,
) -> Vec<String> {
    let mut touched: Vec<(f64, String)> = pegs
        .iter()
        .filter_map(|peg| {
            let (distance, arc) = band.distance_and_arc(&peg.centre_in_board);
            (distance <= peg.radius_m + 0.5 * width_m + tolerance_m)
                .then(|| (arc, peg.name.clone()))
        })
        .collect();
    touched.sort_by(|a, b| a.0.total_cmp(&b.0));
    touched.into_iter().map(|(_, name)| name).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::taut_loop;
    use nalgebra::Point2;

    fn peg(name: &str, x: f64, y: f64) -> Peg {
        Peg {
            name: name.into(),
            centre_in_board: Point2::new(x, y),
            radius_m: 0.005,
            height_m: 0.03,
        }
    }

    #[test]
    fn taut_loop_touches_its_pegs_in_order_and_encloses_the_convex_ones() {
        let pegs = [
            peg("A", 0.08, 0.08),
            peg("B", -0.08, 0.08),
            peg("C", -0.08, -0.08),
            peg("D", -0.03, 0.03),
            peg("E", 0.2, 0.2),
        ];
        let order: Vec<(Point2<f64>, f64)> = pegs[..3]
            .iter()
            .map(|p| (p.centre_in_board, p.radius_m))
            .collect();
        let band = taut_loop(&order, 0.004).expect("loop");
        let mut inside = pegs_inside(&band, &pegs);
        inside.sort();
        assert_eq!(inside, vec!["A", "B", "C", "D"]);
        let touched = pegs_touched(&band, &pegs, 0.004, 0.001);
        assert_eq!(touched.len(), 3);
        // Cyclic order A → B → C (counter-clockwise), from wherever it starts.
        let start = touched
            .iter()
            .position(|name| name == "A")
            .expect("A touched");
        let rotated: Vec<&str> = (0..3).map(|k| touched[(start + k) % 3].as_str()).collect();
        assert_eq!(rotated, vec!["A", "B", "C"]);
    }
}
