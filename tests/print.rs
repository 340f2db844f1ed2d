//! `benchvision print` end to end on the shipped example rig: one SVG and
//! one PDF per target, at millimetre scale (the layout itself is checked
//! against the rig in calib's printable tests).

#![allow(clippy::unwrap_used)]

mod common;

use common::{benchvision, stderr, text};

#[test]
fn prints_every_target_of_the_example_rig_as_svg_and_pdf_in_millimetres() {
    let dir = tempfile::tempdir().unwrap();
    let rig = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/sahr/rig.toml");
    let output = benchvision(&["print", "--rig", &text(&rig), "--out", &text(dir.path())]);
    assert!(output.status.success(), "{}", stderr(&output));
    for target in ["table", "robot_right", "robot_left", "watch"] {
        let svg = std::fs::read_to_string(dir.path().join(format!("{target}.svg"))).unwrap();
        assert!(
            svg.contains("width=\"") && svg.contains("mm\""),
            "{target}.svg is not sized in mm"
        );
        let pdf = std::fs::read(dir.path().join(format!("{target}.pdf"))).unwrap();
        assert!(pdf.starts_with(b"%PDF"), "{target}.pdf");
        assert!(pdf.windows(5).any(|w| w == b"%%EOF"), "{target}.pdf ends");
    }
    // A rig that names no such target is a clear error.
    let output = benchvision(&[
        "print",
        "--rig",
        &text(&rig),
        "--target",
        "nothing",
        "--out",
        &text(dir.path()),
    ]);
    assert!(!output.status.success());
    assert!(stderr(&output).contains("nothing"), "{}", stderr(&output));
}
