use std::path::PathBuf;

/// Everything that can go wrong while opening or reading a frame source.
///
/// Every message names the file or folder it is about, so that one line in
/// the log is enough to find the bad input.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// The path given on the command line does not exist.
    #[error("input does not exist: {}", path.display())]
    InputDoesNotExist { path: PathBuf },
    /// The folder exists but could not be listed (permissions, I/O error).
    #[error("cannot list folder {}: {source}", path.display())]
    ListFolder {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The folder holds no file with a PNG or JPEG extension.
    #[error("no PNG or JPEG images in folder: {}", path.display())]
    NoImages { path: PathBuf },
    /// A frame rate given for an image folder is zero, negative or not finite.
    #[error("frame rate {fps} must be a positive number, for: {}", path.display())]
    InvalidFps { path: PathBuf, fps: f64 },
    /// OpenCV needs the path as UTF-8 text.
    #[error("path is not valid UTF-8 (OpenCV needs UTF-8 paths): {}", path.display())]
    NonUtf8Path { path: PathBuf },
    /// No OpenCV backend could open the file as a video.
    #[error("cannot open video {}: {reason}", path.display())]
    OpenVideo { path: PathBuf, reason: String },
    /// One image file of a folder could not be decoded (per-frame error).
    #[error("cannot decode image {}: {reason}", path.display())]
    DecodeImage { path: PathBuf, reason: String },
    /// One frame in the middle of a video could not be read (per-frame error).
    #[error("frame {index} unreadable in video {}", path.display())]
    VideoFrameUnreadable { path: PathBuf, index: u64 },
    /// The video stopped yielding frames well before its reported length.
    #[error(
        "video ended early after {frames_read} of {frames_expected} frames: {}",
        path.display()
    )]
    VideoEndedEarly {
        path: PathBuf,
        frames_read: u64,
        frames_expected: u64,
    },
    /// `RigInputs::open` was given an empty list.
    #[error("no camera inputs given")]
    NoInputs,
    /// Two inputs were given the same camera name.
    #[error("camera name given twice: {name}")]
    DuplicateCamera { name: String },
    /// Opening the source of one named camera failed.
    #[error("camera {name}: {source}")]
    Camera {
        name: String,
        #[source]
        source: Box<CameraError>,
    },
}

/// A failure of one frame: the caller reports it and goes on with the next
/// frame, so one bad file never aborts a long run.
#[derive(Debug, thiserror::Error)]
#[error("frame {index} skipped: {error}")]
pub struct FrameError {
    /// Index the frame would have had.
    pub index: u64,
    /// File path, or `"<video path> frame <index>"`.
    pub origin: String,
    /// What went wrong (names the file).
    pub error: CameraError,
}
