//! A sheet as a one-page PDF. The page (MediaBox) is the sheet's size in
//! points (72 per inch, 25.4 mm per inch); the content stream first maps
//! millimetres with y down onto it, so every coordinate is written in mm
//! exactly as in the SVG. Text is the standard Helvetica (no embedded font).
//! The catalog asks viewers not to scale the page when printing.

use pdf_writer::{Content, Finish, Name, Pdf, Rect, Ref, Str, TextStr};

use super::{Ink, PrintSheet, Shape};

/// Points per millimetre.
pub(super) const POINTS_PER_MM: f64 = 72.0 / 25.4;

pub(super) fn write(sheet: &PrintSheet) -> Vec<u8> {
    let catalog_id = Ref::new(1);
    let page_tree_id = Ref::new(2);
    let page_id = Ref::new(3);
    let font_id = Ref::new(4);
    let content_id = Ref::new(5);
    let info_id = Ref::new(6);
    let font_name = Name(b"F1");
    let width_pt = (sheet.page.width_mm * POINTS_PER_MM) as f32;
    let height_pt = (sheet.page.height_mm * POINTS_PER_MM) as f32;

    let mut pdf = Pdf::new();
    {
        let mut catalog = pdf.catalog(catalog_id);
        catalog.pages(page_tree_id);
        catalog
            .viewer_preferences()
            .pair(Name(b"PrintScaling"), Name(b"None"));
    }
    pdf.pages(page_tree_id).kids([page_id]).count(1);
    {
        let mut page = pdf.page(page_id);
        page.parent(page_tree_id)
            .media_box(Rect::new(0.0, 0.0, width_pt, height_pt))
            .contents(content_id);
        page.resources().fonts().pair(font_name, font_id);
        page.finish();
    }
    pdf.type1_font(font_id)
        .base_font(Name(b"Helvetica"))
        .encoding_predefined(Name(b"WinAnsiEncoding"));
    pdf.document_info(info_id).title(TextStr(&format!(
        "{} ({}), 1:1 in millimetres",
        sheet.target,
        sheet.page.describe()
    )));

    let mut content = Content::new();
    let scale = POINTS_PER_MM as f32;
    // Millimetres, y down from the top-left corner.
    content.transform([scale, 0.0, 0.0, -scale, 0.0, height_pt]);
    for group in &sheet.groups {
        for shape in &group.shapes {
            draw(&mut content, shape, font_name);
        }
    }
    pdf.stream(content_id, &content.finish());
    pdf.finish()
}

fn draw(content: &mut Content, shape: &Shape, font: Name) {
    match shape {
        Shape::Fill { polygons, ink } => {
            if polygons.is_empty() {
                return;
            }
            let [r, g, b] = rgb(*ink);
            content.set_fill_rgb(r, g, b);
            for polygon in polygons {
                for (index, point) in polygon.iter().enumerate() {
                    let (x, y) = (point.x as f32, point.y as f32);
                    if index == 0 {
                        content.move_to(x, y);
                    } else {
                        content.line_to(x, y);
                    }
                }
                content.close_path();
            }
            content.fill_nonzero();
        }
        Shape::Stroke {
            points,
            width_mm,
            ink,
        } => {
            if points.len() < 2 {
                return;
            }
            let [r, g, b] = rgb(*ink);
            content.set_stroke_rgb(r, g, b);
            content.set_line_width(*width_mm as f32);
            for (index, point) in points.iter().enumerate() {
                let (x, y) = (point.x as f32, point.y as f32);
                if index == 0 {
                    content.move_to(x, y);
                } else {
                    content.line_to(x, y);
                }
            }
            content.stroke();
        }
        Shape::Text {
            anchor,
            size_mm,
            text,
            ink,
        } => {
            let [r, g, b] = rgb(*ink);
            content.set_fill_rgb(r, g, b);
            content.begin_text();
            content.set_font(font, *size_mm as f32);
            // Undo the page's y flip for the glyphs.
            content.set_text_matrix([1.0, 0.0, 0.0, -1.0, anchor.x as f32, anchor.y as f32]);
            let ascii: Vec<u8> = text
                .chars()
                .map(|c| if c.is_ascii() { c as u8 } else { b'?' })
                .collect();
            content.show(Str(&ascii));
            content.end_text();
        }
    }
}

fn rgb(ink: Ink) -> [f32; 3] {
    ink.rgb().map(|channel| f32::from(channel) / 255.0)
}
