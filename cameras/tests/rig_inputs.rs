// Test helpers outside #[test] fns: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use cameras::{CameraError, ImageFolder, RigInputs, Source};
use common::{assert_gray_level, write_corrupt_png, write_uniform_image};

/// Writes `levels.len()` PNGs; `None` writes a corrupt file instead.
fn write_folder(folder: &Path, levels: &[Option<u8>]) {
    for (position, level) in levels.iter().enumerate() {
        let path = folder.join(format!("{position:03}.png"));
        match level {
            Some(level) => write_uniform_image(&path, *level, 3),
            None => write_corrupt_png(&path),
        }
    }
}

#[test]
fn pairs_two_folders_of_unequal_length_by_index() {
    let front = tempfile::tempdir().unwrap();
    let top = tempfile::tempdir().unwrap();
    write_folder(
        front.path(),
        &[Some(10), Some(20), Some(30), Some(40), Some(50)],
    );
    write_folder(top.path(), &[Some(110), Some(120), Some(130)]);

    let inputs = [
        ("front".to_string(), front.path().to_path_buf()),
        ("top".to_string(), top.path().to_path_buf()),
    ];
    let rig = RigInputs::open(&inputs).unwrap();
    assert_eq!(rig.camera_names(), vec!["front", "top"]);
    assert_eq!(rig.len_hint(), Some(5));

    let sets: Vec<_> = rig.collect();
    assert_eq!(sets.len(), 5, "the longer camera's frames all come out");
    for (position, set) in sets.iter().enumerate() {
        assert_eq!(set.index, position as u64);
        assert_eq!(set.stamp_secs, position as f64);
        let names: Vec<&str> = set.frames.iter().map(|(name, _)| name.as_str()).collect();
        let expected_names = if position < 3 {
            vec!["front", "top"]
        } else {
            vec!["front"]
        };
        assert_eq!(names, expected_names, "set {position}");
        for (name, result) in &set.frames {
            let frame = result.as_ref().unwrap();
            assert_eq!(frame.index, position as u64);
            let base = if name == "front" { 10 } else { 110 };
            assert_gray_level(&frame.image, base + 10 * position as u8, 0.0);
        }
    }
}

#[test]
fn set_stamp_comes_from_first_camera_that_decoded() {
    let front = tempfile::tempdir().unwrap();
    let top = tempfile::tempdir().unwrap();
    write_folder(front.path(), &[Some(10), None, Some(30)]);
    write_folder(top.path(), &[Some(110), Some(120), None]);

    let sources = vec![
        ("front".to_string(), Source::open(front.path()).unwrap()),
        (
            "top".to_string(),
            Source::ImageFolder(
                ImageFolder::open(top.path())
                    .unwrap()
                    .with_fps(10.0)
                    .unwrap(),
            ),
        ),
    ];
    let sets: Vec<_> = RigInputs::from_sources(sources).unwrap().collect();
    assert_eq!(sets.len(), 3);
    // Set 1: front failed, so the stamp is top's (index / 10 fps).
    let stamps: Vec<f64> = sets.iter().map(|set| set.stamp_secs).collect();
    assert_eq!(stamps, vec![0.0, 0.1, 2.0]);

    let front_failure = sets[1].frames[0].1.as_ref().unwrap_err();
    assert_eq!(sets[1].frames[0].0, "front");
    assert_eq!(front_failure.index, 1);
    assert!(sets[1].frames[1].1.is_ok());
    assert!(sets[2].frames[1].1.is_err(), "top frame 2 is corrupt");
}

#[test]
fn set_stamp_falls_back_to_index_when_no_camera_decoded() {
    let front = tempfile::tempdir().unwrap();
    write_folder(front.path(), &[Some(10), None]);
    let sources = vec![(
        "front".to_string(),
        Source::ImageFolder(
            ImageFolder::open(front.path())
                .unwrap()
                .with_fps(4.0)
                .unwrap(),
        ),
    )];
    let sets: Vec<_> = RigInputs::from_sources(sources).unwrap().collect();
    assert_eq!(sets.len(), 2);
    assert_eq!(sets[1].stamp_secs, 0.25);
    assert!(sets[1].frames[0].1.is_err());
}

#[test]
fn open_errors_name_the_camera_and_the_path() {
    let front = tempfile::tempdir().unwrap();
    write_folder(front.path(), &[Some(10)]);
    let missing: PathBuf = front.path().join("missing_top");
    let inputs = [
        ("front".to_string(), front.path().to_path_buf()),
        ("top".to_string(), missing.clone()),
    ];
    let error = RigInputs::open(&inputs).unwrap_err();
    assert_eq!(
        error.to_string(),
        format!("camera top: input does not exist: {}", missing.display())
    );

    let duplicate = [
        ("front".to_string(), front.path().to_path_buf()),
        ("front".to_string(), front.path().to_path_buf()),
    ];
    let error = RigInputs::open(&duplicate).unwrap_err();
    assert!(
        matches!(error, CameraError::DuplicateCamera { .. }),
        "{error}"
    );

    let error = RigInputs::open(&[]).unwrap_err();
    assert!(matches!(error, CameraError::NoInputs), "{error}");
}
