//! The sahr preset's slide: robot_right at rest, 10 cm along the table's x
//! in 0.8 s, at rest again; the camera and everything else unmoved.
#![allow(clippy::unwrap_used)]

use datasets::{SahrOptions, SahrRenderer, Slide};

#[test]
fn robot_right_slides_ten_centimetres_and_nothing_else_moves() {
    let options = SahrOptions {
        frames: 75,
        seed: 12,
        static_camera: true,
        slide: Some(Slide::ten_centimetres()),
        ..SahrOptions::default()
    };
    let renderer = SahrRenderer::new(&options).unwrap();
    let at = |frame: u64| renderer.frame_setup(frame).unwrap();
    let x = |frame: u64, target: &str| {
        at(frame)
            .targets
            .iter()
            .find(|(name, _)| name == target)
            .map(|(_, pose)| pose.translation.x)
            .unwrap()
    };
    let start = x(0, "robot_right");
    assert!(
        (x(29, "robot_right") - start).abs() < 1e-12,
        "at rest for 1 s"
    );
    let halfway = x(42, "robot_right") - start; // t = 1.4 s: half the slide
    assert!((halfway - 0.05).abs() < 1e-9, "{halfway}");
    for frame in [54, 60, 74] {
        assert!((x(frame, "robot_right") - start - 0.1).abs() < 1e-12);
    }
    assert_eq!(x(0, "robot_left"), x(74, "robot_left"));
    assert_eq!(at(0).table_from_front, at(74).table_from_front);
}
