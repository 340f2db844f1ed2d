// Test helpers outside #[test] fns: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use cameras::{CameraError, Source};
use common::{assert_gray_level, uniform_image, HEIGHT, WIDTH};
use opencv::core::{MatTraitConst, Size};
use opencv::videoio::{VideoWriter, VideoWriterTrait, VideoWriterTraitConst};

const FRAMES: u8 = 10;
const FPS: f64 = 25.0;

/// Writes `FRAMES` uniform frames (frame k at gray level 20·k) as MJPG AVI.
fn write_test_video(path: &Path) {
    let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut writer = VideoWriter::new(
        path.to_str().unwrap(),
        fourcc,
        FPS,
        Size::new(WIDTH, HEIGHT),
        true,
    )
    .unwrap();
    assert!(
        writer.is_opened().unwrap(),
        "OpenCV VideoWriter cannot write MJPG AVI on this machine (is the FFmpeg backend installed?)"
    );
    for k in 0..FRAMES {
        writer.write(&uniform_image(20 * k, 3)).unwrap();
    }
    writer.release().unwrap();
}

#[test]
fn reads_written_video_with_container_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("test.avi");
    write_test_video(&path);

    let mut source = Source::open(&path).unwrap();
    assert!(matches!(source, Source::Video(_)));
    assert_eq!(source.len_hint(), Some(u64::from(FRAMES)));
    assert!((source.fps().unwrap() - FPS).abs() < 1e-6);

    let frames: Vec<_> = source.by_ref().map(|result| result.unwrap()).collect();
    assert_eq!(frames.len(), usize::from(FRAMES));
    for (k, frame) in frames.iter().enumerate() {
        assert_eq!(frame.index, k as u64);
        let expected_secs = k as f64 / FPS;
        assert!(
            (frame.stamp_secs - expected_secs).abs() < 1e-3,
            "frame {k}: stamp {} s, expected {expected_secs} s",
            frame.stamp_secs
        );
        assert_eq!(frame.image.cols(), WIDTH);
        assert_eq!(frame.image.rows(), HEIGHT);
        assert_gray_level(&frame.image, 20 * k as u8, 3.0);
        assert_eq!(frame.origin, format!("{} frame {k}", path.display()));
    }
}

/// Offsets of JPEG start-of-image markers, one per MJPG frame.
fn jpeg_starts(bytes: &[u8]) -> Vec<usize> {
    bytes
        .windows(3)
        .enumerate()
        .filter(|(_, window)| *window == [0xFF, 0xD8, 0xFF])
        .map(|(offset, _)| offset)
        .collect()
}

#[test]
fn corrupt_frame_in_the_middle_is_skipped_and_reading_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.avi");
    write_test_video(&path);
    let mut bytes = std::fs::read(&path).unwrap();
    let starts = jpeg_starts(&bytes);
    assert_eq!(starts.len(), usize::from(FRAMES));
    let corrupt_index = 5;
    // Destroy the JPEG headers of frame 5 (same length, so the AVI index
    // still points at every other frame).
    for byte in &mut bytes[starts[corrupt_index]..starts[corrupt_index] + 200] {
        *byte = 0;
    }
    std::fs::write(&path, bytes).unwrap();

    let results: Vec<_> = Source::open(&path).unwrap().collect();
    assert_eq!(results.len(), usize::from(FRAMES), "one result per index");
    for (k, result) in results.iter().enumerate() {
        match result {
            Ok(frame) => {
                assert_ne!(k, corrupt_index, "corrupt frame decoded");
                assert_eq!(frame.index, k as u64);
                assert!((frame.stamp_secs - k as f64 / FPS).abs() < 1e-3);
                assert_gray_level(&frame.image, 20 * k as u8, 3.0);
            }
            Err(skipped) => {
                assert_eq!(k, corrupt_index, "frame {k} lost: {skipped}");
                assert_eq!(skipped.index, k as u64);
                assert!(matches!(
                    skipped.error,
                    CameraError::VideoFrameUnreadable { .. }
                ));
                assert!(skipped.to_string().contains(&path.display().to_string()));
            }
        }
    }
}

#[test]
fn file_that_is_not_a_video_is_an_error_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.txt");
    std::fs::write(&path, "this is not a video").unwrap();
    let error = Source::open(&path).unwrap_err();
    assert!(matches!(error, CameraError::OpenVideo { .. }), "{error}");
    let message = error.to_string();
    assert!(
        message.starts_with(&format!("cannot open video {}: ", path.display())),
        "{message}"
    );
}

fn real_video_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/real/caliscope-charuco-4cam/cam_0.mp4")
}

#[test]
fn reads_real_charuco_video() {
    let path = real_video_path();
    if !path.exists() {
        eprintln!("SKIPPED: real video {} not found", path.display());
        return;
    }
    let source = Source::open(&path).unwrap();
    let hinted = source.len_hint().unwrap();
    assert!(hinted.abs_diff(111) <= 1, "len_hint {hinted}");
    assert!((source.fps().unwrap() - 6.0).abs() < 1e-3);

    let mut count = 0u64;
    let mut previous_stamp = f64::NEG_INFINITY;
    for result in source {
        let frame = result.unwrap();
        assert_eq!(frame.index, count);
        assert_eq!((frame.image.cols(), frame.image.rows()), (1280, 720));
        assert!(
            frame.stamp_secs > previous_stamp,
            "stamp {} after {previous_stamp}",
            frame.stamp_secs
        );
        previous_stamp = frame.stamp_secs;
        count += 1;
    }
    assert!(count.abs_diff(111) <= 1, "{count} frames");
    // 111 frames at 6 fps: the last is about 18.3 s after the first.
    let expected_last = (count - 1) as f64 / 6.0;
    assert!(
        (previous_stamp - expected_last).abs() < 0.5,
        "last stamp {previous_stamp} s, expected about {expected_last} s"
    );
}
