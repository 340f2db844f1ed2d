//! What a page carries besides the target: the frame axes, marker id
//! labels, the scale square and the ruler.

use super::text::TEXT_SIZE_MM;
use super::*;

/// The frame's origin and its x and y axes: at the origin when there is room
/// clear of every marker (and of a ChArUco board), else beside the target
/// with ticks marking the origin's x and y.
pub(super) fn frame_axes(
    page_from_target: &PageFromTarget,
    obstacles: &[Box2],
    target: &Box2,
) -> Group {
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
pub(super) fn marker_id_labels(markers: &[PrintedMarker], obstacles: &[Box2]) -> Group {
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
pub(super) fn arrow(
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
pub(super) fn scale_square(corner: Point2<f64>) -> Vec<Shape> {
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
pub(super) fn ruler(corner: Point2<f64>) -> Vec<Shape> {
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

pub(super) fn shapes_box(shapes: &[Shape]) -> Option<Box2> {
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

pub(super) fn translate(shape: &mut Shape, shift: Vector2<f64>) {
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
