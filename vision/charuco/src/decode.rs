//! Reading a candidate quad's cells and looking the code up in every
//! dictionary of the rig that has that many bits.

use nalgebra::Point2;

use crate::candidates::Quad;
use crate::dictionary::{pack_bits, CodeBook};
use crate::gray_image::GrayImage;
use crate::homography::Homography;

/// Share of the border cells that may read white (OpenCV allows 0.35; with
/// four dictionaries searched at once we are stricter where cells are large
/// enough to read sharply: there a white border cell means the quad is not
/// the marker's border, e.g. the outline of its white margin).
const MAX_BORDER_ERROR_RATE: f64 = 0.15;
/// Cells smaller than this (px) blur into the white gap round a ChArUco
/// marker; their border is allowed OpenCV's share of wrong cells.
const SMALL_CELL_PX: f64 = 3.0;
const MAX_SMALL_CELL_BORDER_ERROR_RATE: f64 = 0.35;

/// The share of border cells that may read wrong in a marker of `side`
/// cells whose quad has this perimeter.
fn border_error_rate(perimeter_px: f64, side: usize) -> f64 {
    if perimeter_px / 4.0 / (side as f64) < SMALL_CELL_PX {
        MAX_SMALL_CELL_BORDER_ERROR_RATE
    } else {
        MAX_BORDER_ERROR_RATE
    }
}
/// Gray levels between the dark and bright cell groups below which a quad is
/// not a printed marker.
const MIN_CELL_CONTRAST: f64 = 20.0;
/// Cell samples at these offsets from the cell centre, in cells: the centre
/// region, away from the blur of neighbouring cells.
const CELL_SAMPLE_OFFSETS: [f64; 3] = [-0.22, 0.0, 0.22];

/// Whether printed markers are black on white, white on black, or either.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MarkerPolarity {
    /// Black border on a white surround (the usual print).
    #[default]
    BlackOnWhite,
    /// White border on black (e.g. the caliscope board).
    WhiteOnBlack,
    /// Try both.
    Either,
}

/// A marker whose code was read: corners in the marker's own order TL, TR,
/// BR, BL (still whole-pixel accurate).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedMarker {
    /// Index of the code book (dictionary) in the detector's list.
    pub book: usize,
    pub id: u32,
    pub corners: [Point2<f64>; 4],
    pub bit_errors: u32,
    /// True when the marker is printed white on black.
    pub inverted: bool,
    /// Mean gray level of the border cells' colour (dark for a black-on-white
    /// marker) and of the other colour (the surround's).
    pub inside_level: f64,
    pub outside_level: f64,
}

/// Reads `quad` for every bit size present in `books` and returns the best
/// match, if any.
pub fn decode_quad(
    image: &GrayImage,
    quad: &Quad,
    books: &[CodeBook],
    polarity: MarkerPolarity,
) -> Option<DecodedMarker> {
    let mut sizes: Vec<u32> = books
        .iter()
        .map(|book| book.dictionary.marker_bits)
        .collect();
    sizes.sort_unstable();
    sizes.dedup();
    let unit_square = [
        Point2::new(0.0, 0.0),
        Point2::new(1.0, 0.0),
        Point2::new(1.0, 1.0),
        Point2::new(0.0, 1.0),
    ];
    let homography = Homography::from_four_points(&unit_square, &quad.corners)?;
    let mut best: Option<DecodedMarker> = None;
    for bits in sizes {
        let side = bits as usize + 2;
        // A one-sample read of the border rejects most candidates cheaply.
        let error_rate = border_error_rate(quad.perimeter(), side);
        if !border_plausible(image, &homography, side, polarity, error_rate) {
            continue;
        }
        let Some(cells) = read_cells(image, &homography, side, &CELL_SAMPLE_OFFSETS) else {
            continue;
        };
        for &inverted in inversions(polarity) {
            let Some(code) = code_from_cells(&cells, bits as usize, inverted, error_rate) else {
                continue;
            };
            for (book_index, book) in books.iter().enumerate() {
                if book.dictionary.marker_bits != bits {
                    continue;
                }
                let Some(found) = book.identify(code.word) else {
                    continue;
                };
                if best
                    .as_ref()
                    .is_some_and(|best| best.bit_errors <= found.bit_errors)
                {
                    continue;
                }
                // Turning the read grid clockwise `rotation` times makes it
                // upright, so the marker's corner j is the quad's corner j − rotation.
                let corners = std::array::from_fn(|j| quad.corners[(j + 4 - found.rotation) % 4]);
                best = Some(DecodedMarker {
                    book: book_index,
                    id: found.id,
                    corners,
                    bit_errors: found.bit_errors,
                    inverted,
                    inside_level: code.inside_level,
                    outside_level: code.outside_level,
                });
            }
        }
    }
    best
}

/// Whether `quad` may be a black-bordered square code `side` cells across
/// (an AprilTag's black square, border included): the one-sample border read
/// that screens ArUco candidates, black on white only.
pub(crate) fn dark_border_plausible(image: &GrayImage, quad: &Quad, side: usize) -> bool {
    let unit_square = [
        Point2::new(0.0, 0.0),
        Point2::new(1.0, 0.0),
        Point2::new(1.0, 1.0),
        Point2::new(0.0, 1.0),
    ];
    Homography::from_four_points(&unit_square, &quad.corners).is_some_and(|homography| {
        border_plausible(
            image,
            &homography,
            side,
            MarkerPolarity::BlackOnWhite,
            border_error_rate(quad.perimeter(), side),
        )
    })
}

/// What the cells of a marker read where a pose puts it, against the code
/// that should be there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CodeAgreement {
    /// Cells that read as the code says (the border as the border's colour).
    pub agreeing: usize,
    /// Cells read.
    pub read: usize,
    /// Inner (code) cells that read the other way.
    pub inner_wrong: usize,
    /// Mean gray level of the cells read dark and of those read bright.
    pub dark_level: f64,
    pub bright_level: f64,
}

/// How many cells of the marker at `corners` (TL, TR, BR, BL) read as the
/// `expected` upright code says (`true` = white, inner bits row-major; the
/// border must read dark), or `None` outside the image. This checks a pose
/// against the image content without decoding.
pub fn code_agreement(
    image: &GrayImage,
    corners: &[Point2<f64>; 4],
    expected: &[bool],
    bits: usize,
    inverted: bool,
) -> Option<CodeAgreement> {
    let side = bits + 2;
    let unit_square = [
        Point2::new(0.0, 0.0),
        Point2::new(1.0, 0.0),
        Point2::new(1.0, 1.0),
        Point2::new(0.0, 1.0),
    ];
    let homography = Homography::from_four_points(&unit_square, corners)?;
    let cells = read_cells(image, &homography, side, &CELL_SAMPLE_OFFSETS)?;
    let threshold = otsu_threshold(&cells)?;
    let (mut agreeing, mut inner_wrong) = (0, 0);
    let (mut dark_sum, mut dark_count, mut bright_sum) = (0.0, 0usize, 0.0);
    for row in 0..side {
        for column in 0..side {
            let value = cells[row * side + column];
            if value >= threshold {
                bright_sum += value;
            } else {
                dark_sum += value;
                dark_count += 1;
            }
            let white = (value >= threshold) != inverted;
            let on_border = row == 0 || column == 0 || row == side - 1 || column == side - 1;
            let expected_white = !on_border && expected[(row - 1) * bits + (column - 1)];
            if white == expected_white {
                agreeing += 1;
            } else if !on_border {
                inner_wrong += 1;
            }
        }
    }
    let read = side * side;
    Some(CodeAgreement {
        agreeing,
        read,
        inner_wrong,
        dark_level: dark_sum / dark_count.max(1) as f64,
        bright_level: bright_sum / (read - dark_count).max(1) as f64,
    })
}

fn inversions(polarity: MarkerPolarity) -> &'static [bool] {
    match polarity {
        MarkerPolarity::BlackOnWhite => &[false],
        MarkerPolarity::WhiteOnBlack => &[true],
        MarkerPolarity::Either => &[false, true],
    }
}

/// Mean gray level of each cell of a `side`×`side` grid spanning the quad
/// (`homography` maps the unit square onto it), sampled at `offsets` (in
/// cells) around each cell centre.
fn read_cells(
    image: &GrayImage,
    homography: &Homography,
    side: usize,
    offsets: &[f64],
) -> Option<Vec<f64>> {
    let cell = 1.0 / side as f64;
    let samples = (offsets.len() * offsets.len()) as f64;
    let mut cells = Vec::with_capacity(side * side);
    for row in 0..side {
        for column in 0..side {
            let mut sum = 0.0;
            for dy in offsets {
                for dx in offsets {
                    let pixel = homography.apply(Point2::new(
                        (column as f64 + 0.5 + dx) * cell,
                        (row as f64 + 0.5 + dy) * cell,
                    ));
                    sum += image.sample(pixel.x, pixel.y)?;
                }
            }
            cells.push(sum / samples);
        }
    }
    Some(cells)
}

/// True when the border cells, one sample each, are mostly of the border's
/// colour relative to the inner cells: a necessary condition for a marker
/// of this size, checked before the full read.
fn border_plausible(
    image: &GrayImage,
    homography: &Homography,
    side: usize,
    polarity: MarkerPolarity,
    error_rate: f64,
) -> bool {
    let Some(cells) = read_cells(image, homography, side, &[0.0]) else {
        return false;
    };
    // Mid-range rather than Otsu: no sort, and good enough to reject.
    let (low, high) = cells.iter().fold((f64::MAX, f64::MIN), |(low, high), &v| {
        (low.min(v), high.max(v))
    });
    if high - low < MIN_CELL_CONTRAST {
        return false;
    }
    let threshold = 0.5 * (low + high);
    let border_cells = 4 * side - 4;
    let mut dark_border = 0usize;
    for row in 0..side {
        for column in 0..side {
            let on_border = row == 0 || column == 0 || row == side - 1 || column == side - 1;
            if on_border && cells[row * side + column] < threshold {
                dark_border += 1;
            }
        }
    }
    // Twice the final tolerance: one sample per cell is noisier.
    let allowed = (2.0 * error_rate * border_cells as f64).ceil() as usize;
    inversions(polarity).iter().any(|&inverted| {
        let wrong = if inverted {
            dark_border
        } else {
            border_cells - dark_border
        };
        wrong <= allowed
    })
}

struct ReadCode {
    word: u64,
    inside_level: f64,
    outside_level: f64,
}

/// Splits the cells into dark and bright (Otsu), checks the border and packs
/// the inner bits (`true` = white, as OpenCV's dictionaries store them).
fn code_from_cells(
    cells: &[f64],
    bits: usize,
    inverted: bool,
    error_rate: f64,
) -> Option<ReadCode> {
    let threshold = otsu_threshold(cells)?;
    let side = bits + 2;
    let dark: Vec<f64> = cells.iter().copied().filter(|v| *v < threshold).collect();
    let bright: Vec<f64> = cells.iter().copied().filter(|v| *v >= threshold).collect();
    let mean = |values: &[f64]| values.iter().sum::<f64>() / values.len().max(1) as f64;
    let (dark_level, bright_level) = (mean(&dark), mean(&bright));
    if bright.is_empty() || dark.is_empty() || bright_level - dark_level < MIN_CELL_CONTRAST {
        return None;
    }
    let is_white = |value: f64| (value >= threshold) != inverted;
    let mut border_errors = 0usize;
    let border_cells = 4 * side - 4;
    for row in 0..side {
        for column in 0..side {
            let on_border = row == 0 || column == 0 || row == side - 1 || column == side - 1;
            if on_border && is_white(cells[row * side + column]) {
                border_errors += 1;
            }
        }
    }
    if border_errors as f64 > error_rate * border_cells as f64 {
        return None;
    }
    let mut inner = Vec::with_capacity(bits * bits);
    for row in 1..=bits {
        for column in 1..=bits {
            inner.push(is_white(cells[row * side + column]));
        }
    }
    Some(ReadCode {
        word: pack_bits(&inner),
        inside_level: if inverted { bright_level } else { dark_level },
        outside_level: if inverted { dark_level } else { bright_level },
    })
}

/// The threshold maximising the between-class variance of the values.
fn otsu_threshold(values: &[f64]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let count = sorted.len() as f64;
    let total: f64 = sorted.iter().sum();
    let mut below_sum = 0.0;
    let mut best: Option<(f64, f64)> = None;
    for split in 1..sorted.len() {
        below_sum += sorted[split - 1];
        if sorted[split] - sorted[split - 1] < 1e-9 {
            continue;
        }
        let below = split as f64;
        let above = count - below;
        let mean_below = below_sum / below;
        let mean_above = (total - below_sum) / above;
        let between = below * above * (mean_above - mean_below).powi(2);
        if best.is_none_or(|(score, _)| between > score) {
            best = Some((between, 0.5 * (sorted[split - 1] + sorted[split])));
        }
    }
    best.map(|(_, threshold)| threshold)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_separates_two_clusters() {
        let values = [10.0, 12.0, 11.0, 200.0, 190.0, 205.0];
        let threshold = otsu_threshold(&values).expect("two groups");
        assert!(threshold > 12.0 && threshold < 190.0);
        assert!(otsu_threshold(&[5.0, 5.0]).is_none());
    }
}
