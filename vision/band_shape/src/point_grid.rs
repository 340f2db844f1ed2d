//! Points binned on a square grid, for "which points lie within r of here"
//! without visiting them all.

use std::collections::HashMap;

use nalgebra::Point2;

/// The points of a slice, binned in square cells.
pub(crate) struct PointGrid<'a> {
    points: &'a [Point2<f64>],
    cell_m: f64,
    cells: HashMap<(i64, i64), Vec<usize>>,
}

impl<'a> PointGrid<'a> {
    /// `points` binned in cells `cell_m` wide (a query radius up to one
    /// cell visits the 3×3 cells round the query).
    pub(crate) fn new(points: &'a [Point2<f64>], cell_m: f64) -> PointGrid<'a> {
        let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
        for (index, point) in points.iter().enumerate() {
            cells.entry(cell_of(point, cell_m)).or_default().push(index);
        }
        PointGrid {
            points,
            cell_m,
            cells,
        }
    }

    /// Calls `visit` with the distance of every point closer than
    /// `radius_m` to `query`.
    pub(crate) fn for_each_within(
        &self,
        query: &Point2<f64>,
        radius_m: f64,
        mut visit: impl FnMut(f64),
    ) {
        let reach = (radius_m / self.cell_m).ceil() as i64;
        let (column, row) = cell_of(query, self.cell_m);
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let Some(indices) = self.cells.get(&(column + dx, row + dy)) else {
                    continue;
                };
                for &index in indices {
                    let distance = (self.points[index] - query).norm();
                    if distance < radius_m {
                        visit(distance);
                    }
                }
            }
        }
    }
}

fn cell_of(point: &Point2<f64>, cell_m: f64) -> (i64, i64) {
    (
        (point.x / cell_m).floor() as i64,
        (point.y / cell_m).floor() as i64,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid finds exactly the points a full scan finds.
    #[test]
    fn finds_what_a_full_scan_finds() {
        let points: Vec<Point2<f64>> = (0..500)
            .map(|i| {
                let t = f64::from(i) * 0.37;
                Point2::new(0.05 * t.cos() + 1e-4 * t, 0.03 * (1.7 * t).sin() - 0.02)
            })
            .collect();
        let grid = PointGrid::new(&points, 2e-3);
        for query in points.iter().step_by(7) {
            for radius in [1e-3, 2e-3, 5e-3] {
                let mut found = Vec::new();
                grid.for_each_within(query, radius, |d| found.push(d));
                let mut scanned: Vec<f64> = points
                    .iter()
                    .map(|p| (p - query).norm())
                    .filter(|d| *d < radius)
                    .collect();
                found.sort_by(f64::total_cmp);
                scanned.sort_by(f64::total_cmp);
                assert_eq!(found, scanned);
            }
        }
    }
}
