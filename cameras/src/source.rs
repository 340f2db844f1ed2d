use std::path::Path;

use crate::{CameraError, FrameResult, ImageFolder, VideoFile};

/// One camera's recorded frames: a folder of images or a video file.
#[derive(Debug)]
pub enum Source {
    ImageFolder(ImageFolder),
    Video(VideoFile),
}

impl Source {
    /// A directory opens as an image folder, any other file as a video.
    pub fn open(path: &Path) -> Result<Source, CameraError> {
        if !path.exists() {
            return Err(CameraError::InputDoesNotExist {
                path: path.to_path_buf(),
            });
        }
        if path.is_dir() {
            ImageFolder::open(path).map(Source::ImageFolder)
        } else {
            VideoFile::open(path).map(Source::Video)
        }
    }

    /// Number of frames when known (for a progress bar; a video's count can
    /// be an estimate).
    pub fn len_hint(&self) -> Option<u64> {
        match self {
            Source::ImageFolder(folder) => Some(folder.len()),
            Source::Video(video) => video.frame_count(),
        }
    }

    /// The path as given, for messages and progress bars.
    pub fn name(&self) -> String {
        self.path().display().to_string()
    }

    /// The folder or video file.
    pub fn path(&self) -> &Path {
        match self {
            Source::ImageFolder(folder) => folder.path(),
            Source::Video(video) => video.path(),
        }
    }

    /// Nominal frame rate: the one given for a folder, the container's for a
    /// video.
    pub fn fps(&self) -> Option<f64> {
        match self {
            Source::ImageFolder(folder) => folder.fps(),
            Source::Video(video) => video.fps(),
        }
    }

    /// Next frame, or the error of an unreadable one (report it and call
    /// again); `None` at the end.
    pub fn next_frame(&mut self) -> Option<FrameResult> {
        match self {
            Source::ImageFolder(folder) => folder.next_frame(),
            Source::Video(video) => video.next_frame(),
        }
    }
}

impl Iterator for Source {
    type Item = FrameResult;

    fn next(&mut self) -> Option<FrameResult> {
        self.next_frame()
    }
}
