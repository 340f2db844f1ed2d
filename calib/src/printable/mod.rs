//! Printable targets: one page per rig target, at exact physical scale, as
//! SVG and PDF.
//!
//! # Conventions
//! - Page coordinates are millimetres from the page's top-left corner, x to
//!   the right, y down (SVG's user space with `viewBox` in mm; the PDF maps
//!   them onto points, 72 per inch, with y flipped).
//! - The target is drawn as its printed side is seen: a ChArUco board with
//!   its frame's x to the right and y down (z into the board, away from the
//!   viewer), a `marker_square` or `marker_set` with x to the right and y up
//!   (its markers face +z, towards the viewer). Where every square and
//!   marker cell goes comes from the `rig` crate's target model
//!   ([`rig::TargetSpec::markers`], [`rig::CharucoSpec::is_black`]), the one
//!   the detector and the renderer use; the cells of a marker are OpenCV's
//!   (`charuco::CodeBook`, read from OpenCV's predefined dictionaries), the
//!   cell in row r, column c lying at `TL + (c/n)(TR − TL) + (r/n)(BL − TL)`
//!   with `n` cells along a side, border included.
//! - Every page also carries a 100 mm ruler with millimetre ticks and a
//!   50 mm square (line centres at the stated lengths) to check the print
//!   scale, the target's name, dictionary, lengths and ids, and the target
//!   frame's origin and x, y axes (x red, y green).
//! - The page is the smallest ISO A size from A4 to A0 (portrait or
//!   landscape) that holds the target, its annotations and the margins; a
//!   target too large for A0 gets a page of its own size plus margins.

mod pdf;
mod svg;

use charuco::CodeBook;
use nalgebra::{Point2, Point3, Vector2};
use rig::{CharucoLayout, TargetGeometry, TargetSpec};

use crate::CalibError;

/// ISO 216 A sizes from A4 up, portrait width × height, mm. A4 is the
/// smallest sheet office printers take; smaller pages invite "fit to page".
const ISO_A_SIZES: [(&str, f64, f64); 5] = [
    ("A4", 210.0, 297.0),
    ("A3", 297.0, 420.0),
    ("A2", 420.0, 594.0),
    ("A1", 594.0, 841.0),
    ("A0", 841.0, 1189.0),
];
/// Height of one line of the margin text, mm (about 10 pt type).
const TEXT_SIZE_MM: f64 = 3.5;
/// Height of the target's name, mm.
const TITLE_SIZE_MM: f64 = 5.0;
/// Line spacing as a share of the type size.
const LINE_SPACING: f64 = 1.35;
/// Advance widths of Helvetica's printable ASCII characters (32 to 126),
/// thousandths of the type size (Adobe's Helvetica metrics, which Arial
/// shares): to lay the margin text out as the PDF and most SVG viewers set it.
const HELVETICA_WIDTHS: [u16; 95] = [
    278, 278, 355, 556, 556, 889, 667, 191, 333, 333, 389, 584, 278, 333, 278,
    278, // space … /
    556, 556, 556, 556, 556, 556, 556, 556, 556, 556, // 0 … 9
    278, 278, 584, 584, 584, 556, 1015, // : … @
    667, 667, 722, 722, 667, 611, 778, 722, 278, 500, 667, 556, 833, 722, 778, 667, 778, 722, 667,
    611, 722, 667, 944, 667, 667, 611, // A … Z
    278, 278, 278, 469, 556, 333, // [ … `
    556, 556, 500, 556, 556, 278, 556, 556, 222, 222, 500, 222, 833, 556, 556, 556, 556, 333, 500,
    278, 556, 500, 722, 500, 500, 500, // a … z
    334, 260, 334, 584, // { … ~
];
/// Width of a character outside printable ASCII (never written: the PDF
/// shows it as `?`), as a share of the type size.
const OTHER_CHARACTER_WIDTH: f64 = 0.6;
/// Longest line of margin text, characters (longer id lists wrap).
const MAX_LINE_CHARACTERS: usize = 56;
/// Length of the scale ruler, mm.
pub const RULER_LENGTH_MM: f64 = 100.0;
/// Side of the scale square, mm.
pub const SCALE_SQUARE_MM: f64 = 50.0;
/// Width of thin lines (ruler, square, axes), mm.
const LINE_WIDTH_MM: f64 = 0.25;
/// Gap between the target and the annotations below or beside it, mm.
const BLOCK_GAP_MM: f64 = 10.0;
/// Longest drawn axis, mm.
const AXIS_LENGTH_MM: f64 = 30.0;
/// Shortest axis worth drawing at the origin itself, mm.
const MIN_AXIS_LENGTH_MM: f64 = 10.0;
/// Distance of the axes from the target when they must be drawn beside it, mm.
const AXIS_OFFSET_MM: f64 = 6.0;
/// Clearance kept between drawn axes and any marker's quiet zone, mm.
const AXIS_CLEARANCE_MM: f64 = 2.0;
/// Tolerance for "flat in the target's x–y plane", metres.
const FLAT_TOLERANCE_M: f64 = 1e-7;

/// How to lay a page out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrintOptions {
    /// White margin round everything on the page, mm (printers cannot
    /// print the outer 4–6 mm of a sheet).
    pub margin_mm: f64,
}

impl Default for PrintOptions {
    fn default() -> Self {
        PrintOptions { margin_mm: 12.0 }
    }
}

/// The page a target is printed on.
#[derive(Debug, Clone, PartialEq)]
pub struct PageSize {
    /// `A4` … `A0`, or `custom` for a target larger than A0.
    pub name: String,
    /// Landscape (wider than tall) or portrait.
    pub landscape: bool,
    pub width_mm: f64,
    pub height_mm: f64,
}

impl PageSize {
    /// E.g. `A3 landscape, 420 x 297 mm`.
    pub fn describe(&self) -> String {
        let orientation = if self.landscape {
            "landscape"
        } else {
            "portrait"
        };
        format!(
            "{} {orientation}, {} x {} mm",
            self.name,
            mm_text(self.width_mm),
            mm_text(self.height_mm)
        )
    }
}

/// A colour of ink.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ink {
    Black,
    /// The x axis.
    Red,
    /// The y axis.
    Green,
}

impl Ink {
    fn rgb(self) -> [u8; 3] {
        match self {
            Ink::Black => [0, 0, 0],
            Ink::Red => [220, 0, 0],
            Ink::Green => [0, 150, 0],
        }
    }
}

/// One drawing primitive, in page millimetres.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Closed polygons filled together (non-zero rule, all wound the same
    /// way, so that touching cells print as one area without seams).
    Fill {
        polygons: Vec<Vec<Point2<f64>>>,
        ink: Ink,
    },
    /// An open polyline of `width_mm`, butt caps.
    Stroke {
        points: Vec<Point2<f64>>,
        width_mm: f64,
        ink: Ink,
    },
    /// One line of Helvetica text, `anchor` at the left end of its baseline.
    Text {
        anchor: Point2<f64>,
        size_mm: f64,
        text: String,
        ink: Ink,
    },
}

/// What a group of shapes shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The black squares of a ChArUco board.
    Chessboard,
    /// The black cells of one marker, border included.
    Marker { id: u32 },
    /// The 100 mm ruler.
    Ruler,
    /// The 50 mm square.
    ScaleSquare,
    /// The target frame's origin and x, y axes.
    FrameAxes,
    /// The id printed beside each marker of a marker square or set.
    MarkerIds,
    /// Name, dictionary, lengths, ids, page size.
    Label,
}

/// Shapes that belong together.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    pub role: Role,
    pub shapes: Vec<Shape>,
}

/// Where the target frame lies on the page: `page = origin + 1000 ·
/// (x, y_sign · y)` mm for a point (x, y, 0) of the target frame in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PageFromTarget {
    /// The target frame's origin on the page, mm.
    pub origin_mm: Point2<f64>,
    /// +1 when the target's y runs down the page (ChArUco), −1 when it runs
    /// up (marker squares and sets).
    pub y_sign: f64,
}

impl PageFromTarget {
    /// The page position of a point of the target's x–y plane.
    pub fn apply(&self, point_in_target: &Point3<f64>) -> Point2<f64> {
        Point2::new(
            self.origin_mm.x + 1e3 * point_in_target.x,
            self.origin_mm.y + self.y_sign * 1e3 * point_in_target.y,
        )
    }

    /// The page direction of the target's x axis (always to the right).
    pub fn x_direction(&self) -> Vector2<f64> {
        Vector2::new(1.0, 0.0)
    }

    /// The page direction of the target's y axis.
    pub fn y_direction(&self) -> Vector2<f64> {
        Vector2::new(0.0, self.y_sign)
    }
}

/// One target laid out on one page.
#[derive(Debug, Clone, PartialEq)]
pub struct PrintSheet {
    /// The target's name.
    pub target: String,
    pub page: PageSize,
    /// Where the target frame is on the page.
    pub page_from_target: PageFromTarget,
    /// Everything drawn, back to front.
    pub groups: Vec<Group>,
}

impl PrintSheet {
    /// The page as an SVG document (width and height in mm, `viewBox` in mm).
    pub fn to_svg(&self) -> String {
        svg::write(self)
    }

    /// The page as a one-page PDF (page size in points, 72 per inch).
    pub fn to_pdf(&self) -> Vec<u8> {
        pdf::write(self)
    }

    /// The shapes of the first group with `role`.
    pub fn group(&self, role: Role) -> Option<&Group> {
        self.groups.iter().find(|group| group.role == role)
    }
}

/// An axis-aligned box on the page, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Box2 {
    min: Point2<f64>,
    max: Point2<f64>,
}

impl Box2 {
    fn around(points: impl IntoIterator<Item = Point2<f64>>) -> Option<Box2> {
        let mut points = points.into_iter();
        let first = points.next()?;
        Some(points.fold(
            Box2 {
                min: first,
                max: first,
            },
            |b, p| Box2 {
                min: Point2::new(b.min.x.min(p.x), b.min.y.min(p.y)),
                max: Point2::new(b.max.x.max(p.x), b.max.y.max(p.y)),
            },
        ))
    }

    fn grown(&self, by: f64) -> Box2 {
        Box2 {
            min: self.min - Vector2::new(by, by),
            max: self.max + Vector2::new(by, by),
        }
    }

    fn union(&self, other: &Box2) -> Box2 {
        Box2 {
            min: Point2::new(self.min.x.min(other.min.x), self.min.y.min(other.min.y)),
            max: Point2::new(self.max.x.max(other.max.x), self.max.y.max(other.max.y)),
        }
    }

    fn width(&self) -> f64 {
        self.max.x - self.min.x
    }

    fn height(&self) -> f64 {
        self.max.y - self.min.y
    }

    /// True when the segment from `a` to `b` touches the box (Liang–Barsky).
    fn meets_segment(&self, a: Point2<f64>, b: Point2<f64>) -> bool {
        let d = b - a;
        let (mut low, mut high) = (0.0_f64, 1.0_f64);
        for (p, q) in [
            (-d.x, a.x - self.min.x),
            (d.x, self.max.x - a.x),
            (-d.y, a.y - self.min.y),
            (d.y, self.max.y - a.y),
        ] {
            if p.abs() < 1e-15 {
                if q < 0.0 {
                    return false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    low = low.max(r);
                } else {
                    high = high.min(r);
                }
            }
        }
        low <= high
    }
}

/// One marker as printed: its corners on the page and its cells.
struct PrintedMarker {
    id: u32,
    /// TL, TR, BR, BL on the page, mm.
    corners_mm: [Point2<f64>; 4],
    /// Cells along one side, border included.
    side: usize,
    /// Row-major, `true` = black.
    black: Vec<bool>,
}

impl PrintedMarker {
    /// Page position of marker coordinates `(s, t)`: `s` from TL towards
    /// TR, `t` from TL towards BL, the marker being `[0, 1]²`.
    fn at(&self, s: f64, t: f64) -> Point2<f64> {
        let [tl, tr, _, bl] = self.corners_mm;
        tl + (tr - tl) * s + (bl - tl) * t
    }

    fn cell_polygons(&self) -> Vec<Vec<Point2<f64>>> {
        let n = self.side as f64;
        let mut polygons = Vec::new();
        for row in 0..self.side {
            for column in 0..self.side {
                if !self.black[row * self.side + column] {
                    continue;
                }
                let (s0, s1) = (column as f64 / n, (column + 1) as f64 / n);
                let (t0, t1) = (row as f64 / n, (row + 1) as f64 / n);
                polygons.push(vec![
                    self.at(s0, t0),
                    self.at(s1, t0),
                    self.at(s1, t1),
                    self.at(s0, t1),
                ]);
            }
        }
        polygons
    }

    fn bounds(&self) -> Box2 {
        let cell = (self.corners_mm[1] - self.corners_mm[0]).norm() / self.side as f64;
        Box2 {
            min: Point2::new(
                self.corners_mm
                    .iter()
                    .map(|p| p.x)
                    .fold(f64::INFINITY, f64::min),
                self.corners_mm
                    .iter()
                    .map(|p| p.y)
                    .fold(f64::INFINITY, f64::min),
            ),
            max: Point2::new(
                self.corners_mm
                    .iter()
                    .map(|p| p.x)
                    .fold(f64::NEG_INFINITY, f64::max),
                self.corners_mm
                    .iter()
                    .map(|p| p.y)
                    .fold(f64::NEG_INFINITY, f64::max),
            ),
        }
        // One cell of white all round: the quiet zone a detector needs.
        .grown(cell)
    }
}

/// Lays `target` out on one page at 1:1.
///
/// Errors when a marker id is outside the dictionary or a marker is not
/// printable on a flat sheet: not in the target's x–y plane, or facing away
/// from the printed side (a surveyed `marker_set` whose markers are tilted;
/// print the nominal target instead).
pub fn print_sheet(target: &TargetSpec, options: &PrintOptions) -> Result<PrintSheet, CalibError> {
    let not_printable = |reason: String| CalibError::NotPrintable {
        target: target.name.clone(),
        reason,
    };
    if !(options.margin_mm.is_finite() && options.margin_mm >= 0.0) {
        return Err(CalibError::InvalidOption {
            what: "page margin".into(),
            reason: format!("must be a length in mm, got {}", options.margin_mm),
        });
    }
    let y_sign = match target.geometry {
        TargetGeometry::Charuco(_) => 1.0,
        TargetGeometry::MarkerSquare { .. } | TargetGeometry::MarkerSet(_) => -1.0,
    };
    // Lay the target out with its origin at (0, 0); moved onto the page last.
    let mut page_from_target = PageFromTarget {
        origin_mm: Point2::origin(),
        y_sign,
    };
    let book = CodeBook::new(target.dictionary).map_err(|error| {
        not_printable(format!(
            "cannot load dictionary {}: {error}",
            target.dictionary.name
        ))
    })?;
    let side = target.dictionary.marker_bits as usize + 2;
    let mut markers = Vec::new();
    for marker in target.markers() {
        if let Some(corner) = marker
            .corners_in_target
            .iter()
            .find(|corner| corner.z.abs() > FLAT_TOLERANCE_M)
        {
            return Err(not_printable(format!(
                "marker {} is not in the target's x-y plane (a corner at z = {:.4} mm); print the nominal target",
                marker.id,
                1e3 * corner.z
            )));
        }
        let corners_mm = marker
            .corners_in_target
            .map(|corner| page_from_target.apply(&corner));
        let across = corners_mm[1] - corners_mm[0];
        let down = corners_mm[3] - corners_mm[0];
        if across.perp(&down) <= 0.0 {
            return Err(not_printable(format!(
                "marker {} faces away from the printed side",
                marker.id
            )));
        }
        let Some(code) = book.upright_bits(marker.id) else {
            return Err(not_printable(format!(
                "marker id {} is outside {} (ids 0..{})",
                marker.id, target.dictionary.name, target.dictionary.size
            )));
        };
        let bits = side - 2;
        let black = (0..side * side)
            .map(|index| {
                let (row, column) = (index / side, index % side);
                let border = row == 0 || column == 0 || row == side - 1 || column == side - 1;
                border || !code[(row - 1) * bits + (column - 1)]
            })
            .collect();
        markers.push(PrintedMarker {
            id: marker.id,
            corners_mm,
            side,
            black,
        });
    }
    let Some(first_marker) = markers.first() else {
        return Err(not_printable("it has no markers".into()));
    };

    let mut groups = Vec::new();
    // What the axes must keep clear of, and the target's extent.
    let mut obstacles: Vec<Box2> = markers.iter().map(PrintedMarker::bounds).collect();
    let mut target_box = obstacles
        .iter()
        .skip(1)
        .fold(first_marker.bounds(), |b, o| b.union(o));
    if let TargetGeometry::Charuco(board) = &target.geometry {
        let square_mm = 1e3 * board.square_length_m;
        let mut squares = Vec::new();
        for row in 0..board.squares_y {
            for column in 0..board.squares_x {
                if board.is_black(column, row) {
                    let x = f64::from(column) * square_mm;
                    let y = f64::from(row) * square_mm;
                    squares.push(vec![
                        Point2::new(x, y),
                        Point2::new(x + square_mm, y),
                        Point2::new(x + square_mm, y + square_mm),
                        Point2::new(x, y + square_mm),
                    ]);
                }
            }
        }
        groups.push(Group {
            role: Role::Chessboard,
            shapes: vec![Shape::Fill {
                polygons: squares,
                ink: Ink::Black,
            }],
        });
        let board_box = Box2 {
            min: Point2::origin(),
            max: Point2::new(
                f64::from(board.squares_x) * square_mm,
                f64::from(board.squares_y) * square_mm,
            ),
        };
        obstacles = vec![board_box];
        target_box = target_box.union(&board_box);
    }
    for marker in &markers {
        groups.push(Group {
            role: Role::Marker { id: marker.id },
            shapes: vec![Shape::Fill {
                polygons: marker.cell_polygons(),
                ink: Ink::Black,
            }],
        });
    }
    let axes = frame_axes(&page_from_target, &obstacles, &target_box);
    let mut drawing_box = shapes_box(&axes.shapes).map_or(target_box, |b| b.union(&target_box));
    groups.push(axes);
    if target.charuco().is_none() {
        let ids = marker_id_labels(&markers, &obstacles);
        if let Some(ids_box) = shapes_box(&ids.shapes) {
            drawing_box = drawing_box.union(&ids_box);
        }
        groups.push(ids);
    }

    // The annotations: scale square, ruler, text (sized with the longest
    // page description there can be).
    let mut lines = label_lines(target);
    let label_count = lines.len();
    lines.extend(page_lines("custom landscape, 99999 x 99999 mm"));
    let text = Vector2::new(
        lines
            .iter()
            .map(|(size, text)| text_width_mm(text, *size))
            .fold(0.0, f64::max),
        lines.iter().map(|(size, _)| size * LINE_SPACING).sum(),
    );

    // The smallest page of every arrangement: the annotations stacked or in
    // one row, below the target or beside it.
    let (page, strip_offset, strip, content) = [StripLayout::Row, StripLayout::Stacked]
        .into_iter()
        .flat_map(|strip| {
            let size = strip.size(text);
            let below = (
                Vector2::new(0.0, drawing_box.height() + BLOCK_GAP_MM),
                Vector2::new(
                    drawing_box.width().max(size.x),
                    drawing_box.height() + BLOCK_GAP_MM + size.y,
                ),
            );
            let beside = (
                Vector2::new(drawing_box.width() + BLOCK_GAP_MM, 0.0),
                Vector2::new(
                    drawing_box.width() + BLOCK_GAP_MM + size.x,
                    drawing_box.height().max(size.y),
                ),
            );
            [below, beside].map(|(offset, content)| {
                (page_for(content, options.margin_mm), offset, strip, content)
            })
        })
        .min_by(|a, b| (a.0.width_mm * a.0.height_mm).total_cmp(&(b.0.width_mm * b.0.height_mm)))
        .ok_or_else(|| not_printable("no page layout".into()))?;

    // Centre the content on the page.
    let content_origin = Point2::new(
        (page.width_mm - content.x) / 2.0,
        (page.height_mm - content.y) / 2.0,
    );
    let shift = content_origin - drawing_box.min;
    for group in &mut groups {
        for shape in &mut group.shapes {
            translate(shape, shift);
        }
    }
    page_from_target.origin_mm += shift;
    let strip_origin = content_origin + strip_offset;
    let (ruler_corner, text_corner) = strip.corners(strip_origin, text);
    groups.push(Group {
        role: Role::ScaleSquare,
        shapes: scale_square(strip_origin),
    });
    groups.push(Group {
        role: Role::Ruler,
        shapes: ruler(ruler_corner),
    });
    let mut label = Vec::new();
    let mut baseline = text_corner.y;
    lines.truncate(label_count);
    lines.extend(page_lines(&page.describe()));
    for (size, text) in lines {
        baseline += size * LINE_SPACING;
        label.push(Shape::Text {
            anchor: Point2::new(text_corner.x, baseline - 0.3 * size),
            size_mm: size,
            text,
            ink: Ink::Black,
        });
    }
    groups.push(Group {
        role: Role::Label,
        shapes: label,
    });
    Ok(PrintSheet {
        target: target.name.clone(),
        page,
        page_from_target,
        groups,
    })
}

/// How the scale square, the ruler and the text sit together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StripLayout {
    /// Square, text, ruler side by side (for wide pages).
    Row,
    /// Square, then the ruler with the text under it (for narrow pages).
    Stacked,
}

/// Height the ruler takes with its numbers, mm.
const RULER_HEIGHT_MM: f64 = 12.0;
/// Width the ruler takes with its `100 mm` label, mm.
const RULER_WIDTH_MM: f64 = RULER_LENGTH_MM + 14.0;

impl StripLayout {
    /// Width and height of the strip for text of size `text`.
    fn size(self, text: Vector2<f64>) -> Vector2<f64> {
        match self {
            StripLayout::Row => Vector2::new(
                SCALE_SQUARE_MM + BLOCK_GAP_MM + text.x + BLOCK_GAP_MM + RULER_WIDTH_MM,
                SCALE_SQUARE_MM.max(text.y).max(RULER_HEIGHT_MM),
            ),
            StripLayout::Stacked => Vector2::new(
                SCALE_SQUARE_MM + BLOCK_GAP_MM + text.x.max(RULER_WIDTH_MM),
                SCALE_SQUARE_MM.max(RULER_HEIGHT_MM + text.y),
            ),
        }
    }

    /// Top-left corners of the ruler and of the text, for a strip whose
    /// top-left corner (and the scale square's) is `origin`.
    fn corners(self, origin: Point2<f64>, text: Vector2<f64>) -> (Point2<f64>, Point2<f64>) {
        let column = origin + Vector2::new(SCALE_SQUARE_MM + BLOCK_GAP_MM, 0.0);
        match self {
            StripLayout::Row => (column + Vector2::new(text.x + BLOCK_GAP_MM, 0.0), column),
            StripLayout::Stacked => (column, column + Vector2::new(0.0, RULER_HEIGHT_MM)),
        }
    }
}

/// The smallest A4…A0 page holding `content` plus margins, else a page of
/// exactly that size.
fn page_for(content: Vector2<f64>, margin_mm: f64) -> PageSize {
    let needed = content + Vector2::new(2.0 * margin_mm, 2.0 * margin_mm);
    for (name, short, long) in ISO_A_SIZES {
        for landscape in [false, true] {
            let (width, height) = if landscape {
                (long, short)
            } else {
                (short, long)
            };
            if needed.x <= width && needed.y <= height {
                return PageSize {
                    name: name.into(),
                    landscape,
                    width_mm: width,
                    height_mm: height,
                };
            }
        }
    }
    let (width, height) = (needed.x.ceil(), needed.y.ceil());
    PageSize {
        name: "custom".into(),
        landscape: width > height,
        width_mm: width,
        height_mm: height,
    }
}

/// Width of `text` set in Helvetica at `size_mm`, mm.
fn text_width_mm(text: &str, size_mm: f64) -> f64 {
    text.chars()
        .map(|c| {
            let code = c as usize;
            if (32..127).contains(&code) {
                f64::from(HELVETICA_WIDTHS[code - 32]) / 1000.0
            } else {
                OTHER_CHARACTER_WIDTH
            }
        })
        .sum::<f64>()
        * size_mm
}

/// The last two lines of the margin text: the page and how to print it.
fn page_lines(page: &str) -> [(f64, String); 2] {
    [
        (TEXT_SIZE_MM, format!("page {page}:")),
        (
            TEXT_SIZE_MM,
            "print at 100 % (actual size), never fit to page".into(),
        ),
    ]
}

/// The text of the margin: `(type size, line)`, ASCII only (the PDF's
/// standard Helvetica).
fn label_lines(target: &TargetSpec) -> Vec<(f64, String)> {
    let dictionary = target.dictionary.name;
    let mut lines = vec![(TITLE_SIZE_MM, target.name.clone())];
    let mut line = |text: String| lines.push((TEXT_SIZE_MM, text));
    let lengths: Vec<f64> = target.markers().iter().map(|m| m.marker_length_m).collect();
    let low = lengths.iter().copied().fold(f64::INFINITY, f64::min);
    let high = lengths.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let marker_length = if high - low < 1e-9 {
        format!("marker length {} mm", mm_text(1e3 * low))
    } else {
        format!(
            "marker lengths {} to {} mm",
            mm_text(1e3 * low),
            mm_text(1e3 * high)
        )
    };
    match &target.geometry {
        TargetGeometry::Charuco(board) => {
            line(format!(
                "ChArUco board {} x {}, dictionary {dictionary}",
                board.squares_x, board.squares_y
            ));
            line(format!(
                "square length {} mm, {marker_length}",
                mm_text(1e3 * board.square_length_m)
            ));
            line(
                match board.layout {
                    CharucoLayout::OpenCv => "layout opencv (OpenCV >= 4.6): top-left square black",
                    CharucoLayout::Legacy => {
                        "layout legacy (OpenCV < 4.6): bottom-left square black"
                    }
                }
                .into(),
            );
        }
        TargetGeometry::MarkerSquare { side_m, .. } => {
            line(format!("marker square, dictionary {dictionary}"));
            line(format!(
                "{marker_length}, side {} mm (centre to centre)",
                mm_text(1e3 * side_m)
            ));
        }
        TargetGeometry::MarkerSet(placements) => {
            line(format!(
                "marker set of {}, dictionary {dictionary}",
                placements.len()
            ));
            line(marker_length);
        }
    }
    for text in wrap(
        &format!("ids {}", id_list(&target.marker_ids())),
        MAX_LINE_CHARACTERS,
    ) {
        line(text);
    }
    match &target.geometry {
        TargetGeometry::Charuco(_) => {
            line("frame: origin at the outer top-left corner,".into());
            line("x right, y down, z into the board (x red, y green)".into());
        }
        TargetGeometry::MarkerSquare { .. } => {
            line("frame: origin at the centre of the square,".into());
            line("x right, y up, z out of the page (x red, y green)".into());
        }
        TargetGeometry::MarkerSet(_) => {
            line("frame: x right, y up, z out of the page (x red, y green)".into());
        }
    }
    line(format!(
        "scale check: ruler {} mm, square {} x {} mm",
        mm_text(RULER_LENGTH_MM),
        mm_text(SCALE_SQUARE_MM),
        mm_text(SCALE_SQUARE_MM)
    ));
    lines
}

/// `0-26` or `0, 1, 2, 3` or `0-4, 9, 12-13`.
fn id_list(ids: &[u32]) -> String {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut parts = Vec::new();
    let mut index = 0;
    while index < sorted.len() {
        let start = sorted[index];
        let mut end = start;
        while index + 1 < sorted.len() && sorted[index + 1] == end + 1 {
            index += 1;
            end = sorted[index];
        }
        parts.push(if end >= start + 2 {
            format!("{start}-{end}")
        } else if end == start + 1 {
            format!("{start}, {end}")
        } else {
            start.to_string()
        });
        index += 1;
    }
    parts.join(", ")
}

/// Splits text at spaces into lines of at most `width` characters.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        if !line.is_empty() && line.len() + 1 + word.len() > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// A length in mm with no trailing zeros: `26.5`, `32`, `0.125`.
fn mm_text(value: f64) -> String {
    let text = format!("{value:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    text.to_string()
}

/// The frame's origin and its x and y axes: at the origin when there is room
/// clear of every marker (and of a ChArUco board), else beside the target
/// with ticks marking the origin's x and y.
fn frame_axes(page_from_target: &PageFromTarget, obstacles: &[Box2], target: &Box2) -> Group {
    let origin = page_from_target.origin_mm;
    let x_direction = page_from_target.x_direction();
    let y_direction = page_from_target.y_direction();
    let clear = |a: Point2<f64>, b: Point2<f64>| {
        obstacles
            .iter()
            .all(|o| !o.grown(AXIS_CLEARANCE_MM).meets_segment(a, b))
    };
    let mut length = AXIS_LENGTH_MM;
    let at_origin = loop {
        if length < MIN_AXIS_LENGTH_MM {
            break false;
        }
        // Room for the arrows, their heads and labels.
        let reach = length + 4.0;
        if clear(origin, origin + x_direction * reach)
            && clear(origin, origin + y_direction * reach)
        {
            break true;
        }
        length -= 5.0;
    };
    let mut shapes = Vec::new();
    if at_origin {
        shapes.extend(arrow(origin, x_direction, length, Ink::Red, "x"));
        shapes.extend(arrow(origin, y_direction, length, Ink::Green, "y"));
        // A small ring round the origin.
        let ring: Vec<Point2<f64>> = (0..=24)
            .map(|k| {
                let angle = f64::from(k) / 24.0 * std::f64::consts::TAU;
                origin + Vector2::new(angle.cos(), angle.sin()) * 1.5
            })
            .collect();
        shapes.push(Shape::Stroke {
            points: ring,
            width_mm: LINE_WIDTH_MM,
            ink: Ink::Black,
        });
        shapes.push(Shape::Text {
            anchor: origin + Vector2::new(-4.5, -2.0),
            size_mm: TEXT_SIZE_MM,
            text: "O".into(),
            ink: Ink::Black,
        });
    } else {
        // x along a line above the target, y along a line left of it, each
        // starting at a tick level with the origin.
        let above = target.min.y - AXIS_OFFSET_MM;
        let left = target.min.x - AXIS_OFFSET_MM;
        let x_start = Point2::new(origin.x, above);
        let y_start = Point2::new(left, origin.y);
        shapes.extend(arrow(x_start, x_direction, AXIS_LENGTH_MM, Ink::Red, "x"));
        shapes.extend(arrow(y_start, y_direction, AXIS_LENGTH_MM, Ink::Green, "y"));
        shapes.push(Shape::Stroke {
            points: vec![
                Point2::new(origin.x, above - 2.5),
                Point2::new(origin.x, target.min.y - 1.0),
            ],
            width_mm: LINE_WIDTH_MM,
            ink: Ink::Red,
        });
        shapes.push(Shape::Stroke {
            points: vec![
                Point2::new(left - 2.5, origin.y),
                Point2::new(target.min.x - 1.0, origin.y),
            ],
            width_mm: LINE_WIDTH_MM,
            ink: Ink::Green,
        });
        shapes.push(Shape::Text {
            anchor: Point2::new(left - 4.0, above - 1.5),
            size_mm: TEXT_SIZE_MM,
            text: "O".into(),
            ink: Ink::Black,
        });
    }
    Group {
        role: Role::FrameAxes,
        shapes,
    }
}

/// `id N` under each marker (above it when another marker is in the way,
/// left out when both are), clear of every marker's quiet zone.
fn marker_id_labels(markers: &[PrintedMarker], obstacles: &[Box2]) -> Group {
    let size = TEXT_SIZE_MM;
    let mut shapes = Vec::new();
    for (index, marker) in markers.iter().enumerate() {
        let text = format!("id {}", marker.id);
        let width = text_width_mm(&text, size);
        let zone = marker.bounds();
        let x = (zone.min.x + zone.max.x - width) / 2.0;
        let below = Point2::new(x, zone.max.y + 1.0 + size);
        let above = Point2::new(x, zone.min.y - 1.0 - 0.3 * size);
        let fits = |anchor: Point2<f64>| {
            let label = Box2 {
                min: anchor - Vector2::new(0.0, size),
                max: anchor + Vector2::new(width, 0.3 * size),
            };
            obstacles.iter().enumerate().all(|(other, o)| {
                other == index
                    || label.max.x < o.min.x
                    || label.min.x > o.max.x
                    || label.max.y < o.min.y
                    || label.min.y > o.max.y
            })
        };
        if let Some(anchor) = [below, above].into_iter().find(|&a| fits(a)) {
            shapes.push(Shape::Text {
                anchor,
                size_mm: size,
                text,
                ink: Ink::Black,
            });
        }
    }
    Group {
        role: Role::MarkerIds,
        shapes,
    }
}

/// An arrow from `start` along `direction` (a unit vector), with a filled
/// head and a one-letter label past its tip.
fn arrow(
    start: Point2<f64>,
    direction: Vector2<f64>,
    length: f64,
    ink: Ink,
    label: &str,
) -> Vec<Shape> {
    let tip = start + direction * length;
    let normal = Vector2::new(-direction.y, direction.x);
    let head_length = 3.0;
    let base = tip - direction * head_length;
    let mut head = vec![tip, base + normal * 1.2, base - normal * 1.2];
    // Every filled polygon winds the same way (clockwise on the page).
    if (head[1] - head[0]).perp(&(head[2] - head[0])) < 0.0 {
        head.swap(1, 2);
    }
    let label_at = tip + direction * 2.0 + Vector2::new(-0.3 * TEXT_SIZE_MM, 0.35 * TEXT_SIZE_MM);
    vec![
        Shape::Stroke {
            points: vec![start, base],
            width_mm: 2.0 * LINE_WIDTH_MM,
            ink,
        },
        Shape::Fill {
            polygons: vec![head],
            ink,
        },
        Shape::Text {
            anchor: label_at
                + Vector2::new(
                    0.5 * TEXT_SIZE_MM * direction.x,
                    0.5 * TEXT_SIZE_MM * direction.y,
                ),
            size_mm: TEXT_SIZE_MM,
            text: label.into(),
            ink,
        },
    ]
}

/// The 50 mm square with its top-left corner at `corner` (line centres on
/// the square's edges).
fn scale_square(corner: Point2<f64>) -> Vec<Shape> {
    let s = SCALE_SQUARE_MM;
    vec![
        Shape::Stroke {
            points: vec![
                corner,
                corner + Vector2::new(s, 0.0),
                corner + Vector2::new(s, s),
                corner + Vector2::new(0.0, s),
                corner,
            ],
            width_mm: LINE_WIDTH_MM,
            ink: Ink::Black,
        },
        Shape::Text {
            anchor: corner + Vector2::new(s / 2.0 - 6.0, s / 2.0 + 1.2),
            size_mm: TEXT_SIZE_MM,
            text: format!("{} mm", mm_text(s)),
            ink: Ink::Black,
        },
    ]
}

/// The 100 mm ruler: a base line with its top-left end at `corner`, and
/// ticks down from it every millimetre (longer every 5 and 10 mm), numbered
/// every 10 mm.
fn ruler(corner: Point2<f64>) -> Vec<Shape> {
    let base_y = corner.y + 4.0;
    let mut shapes = vec![Shape::Stroke {
        points: vec![
            Point2::new(corner.x, base_y),
            Point2::new(corner.x + RULER_LENGTH_MM, base_y),
        ],
        width_mm: LINE_WIDTH_MM,
        ink: Ink::Black,
    }];
    let ticks = RULER_LENGTH_MM as u32;
    for mm in 0..=ticks {
        let length = if mm % 10 == 0 {
            5.0
        } else if mm % 5 == 0 {
            3.5
        } else {
            2.0
        };
        let x = corner.x + f64::from(mm);
        shapes.push(Shape::Stroke {
            points: vec![Point2::new(x, base_y), Point2::new(x, base_y + length)],
            width_mm: 0.15,
            ink: Ink::Black,
        });
        if mm % 10 == 0 {
            let text = mm.to_string();
            let width = text_width_mm(&text, 2.5);
            shapes.push(Shape::Text {
                anchor: Point2::new(x - width / 2.0, base_y - 1.0),
                size_mm: 2.5,
                text,
                ink: Ink::Black,
            });
        }
    }
    shapes.push(Shape::Text {
        anchor: Point2::new(corner.x + RULER_LENGTH_MM + 3.0, base_y + 3.0),
        size_mm: TEXT_SIZE_MM,
        text: format!("{} mm", mm_text(RULER_LENGTH_MM)),
        ink: Ink::Black,
    });
    shapes
}

fn shapes_box(shapes: &[Shape]) -> Option<Box2> {
    let mut points = Vec::new();
    for shape in shapes {
        match shape {
            Shape::Fill { polygons, .. } => points.extend(polygons.iter().flatten().copied()),
            Shape::Stroke { points: line, .. } => points.extend(line.iter().copied()),
            Shape::Text {
                anchor,
                size_mm,
                text,
                ..
            } => {
                points.push(*anchor + Vector2::new(0.0, -size_mm));
                points.push(*anchor + Vector2::new(text_width_mm(text, *size_mm), 0.3 * size_mm));
            }
        }
    }
    Box2::around(points)
}

fn translate(shape: &mut Shape, shift: Vector2<f64>) {
    match shape {
        Shape::Fill { polygons, .. } => {
            for point in polygons.iter_mut().flatten() {
                *point += shift;
            }
        }
        Shape::Stroke { points, .. } => {
            for point in points {
                *point += shift;
            }
        }
        Shape::Text { anchor, .. } => *anchor += shift,
    }
}

#[cfg(test)]
mod tests;
