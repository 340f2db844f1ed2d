// Test helpers outside #[test] fns: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use cameras::{CameraError, ImageFolder, Source};
use common::{assert_gray_level, write_corrupt_png, write_uniform_image};

/// File name, gray level, channels; names chosen so that creation order,
/// extension case and lexical order all differ.
const FOLDER_IMAGES: [(&str, u8, i32); 5] = [
    ("frame_03.jpeg", 160, 3),
    ("frame_00.png", 10, 3),
    ("frame_02.PNG", 110, 1),
    ("frame_04.png", 210, 3),
    ("frame_01.jpg", 60, 3),
];

fn write_folder(folder: &Path) {
    for (name, level, channels) in FOLDER_IMAGES {
        write_uniform_image(&folder.join(name), level, channels);
    }
    std::fs::write(folder.join("notes.txt"), "not an image").unwrap();
    std::fs::write(folder.join("frame_00b.bmp"), "not listed either").unwrap();
    std::fs::create_dir(folder.join("subdir.png")).unwrap();
}

#[test]
fn reads_images_in_file_name_order_with_index_stamps() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path());

    let mut source = Source::open(dir.path()).unwrap();
    assert_eq!(source.len_hint(), Some(5));
    assert_eq!(source.name(), dir.path().display().to_string());

    let frames: Vec<_> = source.by_ref().map(|result| result.unwrap()).collect();
    assert_eq!(frames.len(), 5);
    let expected_levels = [10, 60, 110, 160, 210];
    let expected_names = [
        "frame_00.png",
        "frame_01.jpg",
        "frame_02.PNG",
        "frame_03.jpeg",
        "frame_04.png",
    ];
    for (position, frame) in frames.iter().enumerate() {
        assert_eq!(frame.index, position as u64);
        assert_eq!(frame.stamp_secs, position as f64);
        assert!(
            frame.origin.ends_with(expected_names[position]),
            "{}",
            frame.origin
        );
        // JPEG may shift a uniform level slightly; PNG is exact.
        assert_gray_level(&frame.image, expected_levels[position], 2.0);
    }
    assert!(source.next_frame().is_none(), "iteration ended");
}

#[test]
fn stamps_are_index_over_fps_when_fps_is_given() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path());

    let folder = ImageFolder::open(dir.path())
        .unwrap()
        .with_fps(4.0)
        .unwrap();
    let stamps: Vec<f64> = folder.map(|result| result.unwrap().stamp_secs).collect();
    assert_eq!(stamps, vec![0.0, 0.25, 0.5, 0.75, 1.0]);
}

#[test]
fn rejects_invalid_fps() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(dir.path());
    for fps in [0.0, -5.0, f64::NAN, f64::INFINITY] {
        let error = ImageFolder::open(dir.path())
            .unwrap()
            .with_fps(fps)
            .unwrap_err();
        assert!(matches!(error, CameraError::InvalidFps { .. }), "{error}");
        assert!(error
            .to_string()
            .contains(&dir.path().display().to_string()));
    }
}

#[test]
fn order_is_plain_lexical_not_numeric() {
    let dir = tempfile::tempdir().unwrap();
    write_uniform_image(&dir.path().join("img10.png"), 100, 3);
    write_uniform_image(&dir.path().join("img2.png"), 20, 3);
    let folder = ImageFolder::open(dir.path()).unwrap();
    let names: Vec<_> = folder
        .files()
        .iter()
        .map(|path| path.file_name().unwrap().to_str().unwrap().to_string())
        .collect();
    assert_eq!(names, vec!["img10.png", "img2.png"]);
}

#[test]
fn skips_unreadable_frame_and_keeps_neighbours() {
    let dir = tempfile::tempdir().unwrap();
    write_uniform_image(&dir.path().join("a.png"), 50, 3);
    write_corrupt_png(&dir.path().join("b.png"));
    write_uniform_image(&dir.path().join("c.png"), 150, 3);

    let mut source = Source::open(dir.path()).unwrap();
    let before = source.next_frame().unwrap().unwrap();
    let failed = source.next_frame().unwrap().unwrap_err();
    let after = source.next_frame().unwrap().unwrap();
    assert!(source.next_frame().is_none());

    assert_eq!(before.index, 0);
    assert_gray_level(&before.image, 50, 0.0);

    assert_eq!(failed.index, 1);
    assert!(failed.origin.ends_with("b.png"), "{}", failed.origin);
    assert!(
        matches!(failed.error, CameraError::DecodeImage { .. }),
        "{}",
        failed.error
    );
    let message = failed.to_string();
    assert!(
        message.contains(&dir.path().join("b.png").display().to_string()),
        "{message}"
    );

    assert_eq!(after.index, 2);
    assert_eq!(after.stamp_secs, 2.0);
    assert_gray_level(&after.image, 150, 0.0);
}

#[test]
fn missing_path_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_input");
    let error = Source::open(&missing).unwrap_err();
    assert!(
        matches!(error, CameraError::InputDoesNotExist { .. }),
        "{error}"
    );
    assert!(
        error.to_string().contains(&missing.display().to_string()),
        "{error}"
    );
}

#[test]
fn folder_without_images_is_an_error_naming_it() {
    let empty = tempfile::tempdir().unwrap();
    let with_other_files = tempfile::tempdir().unwrap();
    std::fs::write(with_other_files.path().join("readme.txt"), "x").unwrap();
    std::fs::write(with_other_files.path().join(".hidden.png"), "x").unwrap();

    for folder in [empty.path(), with_other_files.path()] {
        let error = Source::open(folder).unwrap_err();
        assert!(matches!(error, CameraError::NoImages { .. }), "{error}");
        assert_eq!(
            error.to_string(),
            format!("no PNG or JPEG images in folder: {}", folder.display())
        );
    }
}
