//! The rig's `[band]` table, as contract section 3 writes it.
#![allow(clippy::unwrap_used)]

const INTRINSICS: &str = "image_width: 1280\nimage_height: 960\ncamera_matrix: {rows: 3, cols: 3, data: [1000, 0, 639.5, 0, 1000, 479.5, 0, 0, 1]}\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n";

const RIG: &str = r#"reference = "band_board"

[[camera]]
name = "top"
intrinsics = "top.yaml"

[[target]]
name = "band_board"
kind = "marker_square"
dictionary = "DICT_4X4_50"
ids = [0, 1, 2, 3]
marker_length = 0.040
side = 0.40

[band]
board = "band_board"
camera = "top"
height = 0.010
width = 0.004
color_hsv = [[[0, 120, 70], [10, 255, 255]], [[170, 120, 70], [180, 255, 255]]]
pegs = [
  { name = "A", center = [0.08, 0.08], radius = 0.005, height = 0.030 },
  { name = "B", center = [-0.08, 0.08], radius = 0.005, height = 0.030 },
  { name = "C", center = [-0.08, -0.08], radius = 0.005, height = 0.030 },
]
target = ["A", "B", "C"]
"#;

fn load(text: &str) -> Result<rig::Rig, rig::RigError> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("top.yaml"), INTRINSICS).unwrap();
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, text).unwrap();
    rig::Rig::load(&path)
}

#[test]
fn reads_the_contracts_band_table() {
    let rig = load(RIG).unwrap();
    let band = rig.band.as_ref().expect("band");
    assert_eq!(rig.targets[band.board].name, "band_board");
    assert_eq!(rig.cameras[band.camera].name, "top");
    assert_eq!((band.height_m, band.width_m), (0.010, 0.004));
    assert_eq!(band.colour.len(), 2);
    assert_eq!(band.colour[1].low, [170.0, 120.0, 70.0]);
    assert_eq!(band.pegs.len(), 3);
    assert_eq!(
        band.pegs[1].centre_in_board,
        nalgebra::Point2::new(-0.08, 0.08)
    );
    assert_eq!(band.target, Some(vec![0, 1, 2]));
}

#[test]
fn a_rig_without_a_band_has_none() {
    let text = RIG.split("[band]").next().unwrap();
    assert!(load(text).unwrap().band.is_none());
}

#[test]
fn rejects_bad_band_tables_naming_the_rig_file() {
    for (broken, expected) in [
        (
            RIG.replace("board = \"band_board\"\ncamera", "board = \"nope\"\ncamera"),
            "board \"nope\"",
        ),
        (
            RIG.replace("camera = \"top\"\nheight", "camera = \"side\"\nheight"),
            "camera \"side\"",
        ),
        (RIG.replace("width = 0.004", "width = -0.004"), "width"),
        (
            RIG.replace("[10, 255, 255]", "[200, 255, 255]"),
            "color_hsv",
        ),
        (RIG.replace("name = \"B\"", "name = \"A\""), "used twice"),
        (
            RIG.replace("center = [-0.08, 0.08]", "center = [0.084, 0.08]"),
            "overlap",
        ),
        (
            RIG.replace("target = [\"A\", \"B\", \"C\"]", "target = [\"A\", \"Z\"]"),
            "peg \"Z\"",
        ),
    ] {
        let error = load(&broken).expect_err(expected).to_string();
        assert!(
            error.contains(expected) && error.contains("rig.toml"),
            "{error}"
        );
    }
}
