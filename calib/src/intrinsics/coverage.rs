//! Where in the image the corners of the used views fell: distortion is only
//! known where corners were seen, so a calibration whose corners never
//! reached the image's edges extrapolates there.

use serde::Serialize;

use super::CalibrationView;

/// Cells of the coverage grid across and down the image.
const GRID_COLUMNS: usize = 8;
const GRID_ROWS: usize = 6;

/// Corner counts on a grid over the image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coverage {
    pub columns: usize,
    pub rows: usize,
    /// Row-major corner counts.
    pub counts: Vec<usize>,
    /// Share of cells with at least one corner.
    pub covered_share: f64,
    /// Share of the grid's border cells with at least one corner.
    pub border_share: f64,
}

impl Coverage {
    /// The coverage of `views` in an image of `width` × `height` pixels.
    pub fn of(views: &[CalibrationView], width: u32, height: u32) -> Coverage {
        let mut counts = vec![0usize; GRID_COLUMNS * GRID_ROWS];
        for corner in views.iter().flat_map(|view| &view.corners) {
            let column = (corner.pixel.x / f64::from(width) * GRID_COLUMNS as f64).floor();
            let row = (corner.pixel.y / f64::from(height) * GRID_ROWS as f64).floor();
            if column < 0.0 || row < 0.0 {
                continue;
            }
            let (column, row) = (column as usize, row as usize);
            if column < GRID_COLUMNS && row < GRID_ROWS {
                counts[row * GRID_COLUMNS + column] += 1;
            }
        }
        let is_border = |index: usize| {
            let (row, column) = (index / GRID_COLUMNS, index % GRID_COLUMNS);
            row == 0 || column == 0 || row == GRID_ROWS - 1 || column == GRID_COLUMNS - 1
        };
        let covered = counts.iter().filter(|&&count| count > 0).count();
        let border_cells = (0..counts.len()).filter(|&i| is_border(i)).count();
        let border_covered = (0..counts.len())
            .filter(|&i| is_border(i) && counts[i] > 0)
            .count();
        Coverage {
            columns: GRID_COLUMNS,
            rows: GRID_ROWS,
            covered_share: covered as f64 / counts.len() as f64,
            border_share: border_covered as f64 / border_cells as f64,
            counts,
        }
    }

    /// The grid as text, a line per row: `#` many corners, `+` some, `.` none.
    pub fn map(&self) -> String {
        let busiest = self.counts.iter().copied().max().unwrap_or(0).max(1);
        let mut text = String::new();
        for row in 0..self.rows {
            for column in 0..self.columns {
                let count = self.counts[row * self.columns + column];
                text.push(if count == 0 {
                    '.'
                } else if count * 4 >= busiest {
                    '#'
                } else {
                    '+'
                });
            }
            text.push('\n');
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intrinsics::PlanarCorner;
    use nalgebra::{Point2, Point3};

    #[test]
    fn counts_corners_per_cell_and_the_border() {
        let corner = |x: f64, y: f64| PlanarCorner {
            id: 0,
            in_target: Point3::origin(),
            pixel: Point2::new(x, y),
        };
        let views = [CalibrationView {
            name: "a".into(),
            corners: vec![corner(5.0, 5.0), corner(400.0, 300.0), corner(799.0, 599.0)],
        }];
        let coverage = Coverage::of(&views, 800, 600);
        assert_eq!(coverage.counts.iter().sum::<usize>(), 3);
        assert_eq!(coverage.counts[0], 1);
        assert_eq!(coverage.counts[GRID_COLUMNS * GRID_ROWS - 1], 1);
        assert!((coverage.covered_share - 3.0 / 48.0).abs() < 1e-12);
        assert!((coverage.border_share - 2.0 / 24.0).abs() < 1e-12);
        assert_eq!(coverage.map().lines().count(), GRID_ROWS);
    }
}
