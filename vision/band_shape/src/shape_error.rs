//! How far a band loop is from the target loop: symmetric mean
//! point-to-curve distance, Hausdorff distance, and the IoU of the enclosed
//! areas.

use crate::ClosedLoop;

/// Spacing at which both loops are sampled for the distances, metres.
const SAMPLE_SPACING_M: f64 = 0.25e-3;
/// Scanline spacing of the area overlap, metres (the overlap along each line
/// is exact, so the IoU error is of order spacing² / area).
const SCANLINE_SPACING_M: f64 = 0.1e-3;

/// The shape error (contract's `shape_error`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeError {
    pub mean_mm: f64,
    pub hausdorff_mm: f64,
    pub iou: f64,
}

/// The error of `band` against `target`.
pub fn shape_error(band: &ClosedLoop, target: &ClosedLoop) -> Option<ShapeError> {
    if band.len() < 3 || target.len() < 3 {
        return None;
    }
    let one_way = |from: &ClosedLoop, to: &ClosedLoop| -> (f64, f64) {
        let samples = from.densified(SAMPLE_SPACING_M);
        let distances: Vec<f64> = samples
            .points_in_board
            .iter()
            .map(|p| to.distance_to(p))
            .collect();
        let mean = distances.iter().sum::<f64>() / distances.len() as f64;
        let max = distances.iter().copied().fold(0.0, f64::max);
        (mean, max)
    };
    let (mean_ab, max_ab) = one_way(band, target);
    let (mean_ba, max_ba) = one_way(target, band);
    Some(ShapeError {
        mean_mm: 1e3 * 0.5 * (mean_ab + mean_ba),
        hausdorff_mm: 1e3 * max_ab.max(max_ba),
        iou: intersection_over_union(band, target)?,
    })
}

/// IoU of the regions the loops enclose (even-odd), by exact overlaps of
/// the inside intervals along horizontal scanlines.
fn intersection_over_union(a: &ClosedLoop, b: &ClosedLoop) -> Option<f64> {
    let (low_a, high_a) = a.bounds()?;
    let (low_b, high_b) = b.bounds()?;
    let (low, high) = (low_a.y.min(low_b.y), high_a.y.max(high_b.y));
    let rows = ((high - low) / SCANLINE_SPACING_M).ceil() as usize;
    let mut intersection = 0.0;
    let mut union = 0.0;
    for row in 0..rows {
        let y = low + (row as f64 + 0.5) * SCANLINE_SPACING_M;
        let intervals_a = intervals(&a.crossings_at(y));
        let intervals_b = intervals(&b.crossings_at(y));
        let length_a: f64 = intervals_a.iter().map(|(s, e)| e - s).sum();
        let length_b: f64 = intervals_b.iter().map(|(s, e)| e - s).sum();
        let mut overlap = 0.0;
        for (sa, ea) in &intervals_a {
            for (sb, eb) in &intervals_b {
                overlap += (ea.min(*eb) - sa.max(*sb)).max(0.0);
            }
        }
        intersection += overlap;
        union += length_a + length_b - overlap;
    }
    (union > 0.0).then(|| intersection / union)
}

fn intervals(crossings: &[f64]) -> Vec<(f64, f64)> {
    crossings
        .chunks_exact(2)
        .map(|pair| (pair[0], pair[1]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;

    fn square(side: f64, dx: f64) -> ClosedLoop {
        ClosedLoop::counter_clockwise(vec![
            Point2::new(dx, 0.0),
            Point2::new(dx + side, 0.0),
            Point2::new(dx + side, side),
            Point2::new(dx, side),
        ])
    }

    #[test]
    fn identical_loops_have_no_error() {
        let error = shape_error(&square(0.1, 0.0), &square(0.1, 0.0)).expect("error");
        assert!(error.mean_mm < 1e-9 && error.hausdorff_mm < 1e-9);
        assert!((error.iou - 1.0).abs() < 1e-9);
    }

    #[test]
    fn shifted_square_has_the_expected_errors() {
        // Shifted by 1 mm: Hausdorff 1 mm, IoU 99/101.
        let error = shape_error(&square(0.1, 0.001), &square(0.1, 0.0)).expect("error");
        assert!((error.hausdorff_mm - 1.0).abs() < 1e-6, "{error:?}");
        assert!((error.iou - 99.0 / 101.0).abs() < 1e-4, "{error:?}");
        // Mean: the two vertical sides are 1 mm off, the horizontal ones 0
        // except near the ends.
        assert!(error.mean_mm > 0.45 && error.mean_mm < 0.55, "{error:?}");
    }
}
