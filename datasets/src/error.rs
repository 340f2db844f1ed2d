//! The one error type of the crate.

use std::path::PathBuf;

/// Why a scene could not be built, rendered or written.
///
/// Messages that concern a file end with that file's path.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// An OpenCV call failed (dictionary lookup, marker drawing).
    #[error("OpenCV could not {action}: {message}")]
    OpenCv {
        /// What was being done, e.g. `draw marker 3 of DICT_4X4_250`.
        action: String,
        /// OpenCV's own message.
        message: String,
    },
    /// The camera model cannot be rendered through (tilted sensor, skew, a
    /// distortion that folds over inside the image).
    #[error("unsupported camera: {reason}")]
    UnsupportedCamera {
        /// What is wrong with it.
        reason: String,
    },
    /// The options or the scene describe something impossible.
    #[error("invalid {what}: {reason}")]
    Invalid {
        /// Which option or object.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A folder could not be created.
    #[error("cannot create folder ({source}): {path}")]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be read.
    #[error("cannot read ({source}): {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// A line of a JSON Lines file is not a valid record.
    #[error("line {line} is not a valid record ({message}): {path}")]
    ParseLine {
        /// 1-based line number.
        line: usize,
        /// The parser's reason.
        message: String,
        /// The file.
        path: PathBuf,
    },
    /// A file could not be written.
    #[error("cannot write ({source}): {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// An image could not be encoded or written.
    #[error("cannot write image ({source}): {path}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// The encoder's reason.
        #[source]
        source: image::ImageError,
    },
    /// A truth record could not be serialised.
    #[error("cannot serialise frame {frame} ({source}): {path}")]
    Json {
        /// The frame index.
        frame: u64,
        /// The JSON Lines file.
        path: PathBuf,
        /// serde_json's reason.
        #[source]
        source: serde_json::Error,
    },
    /// The rig file or intrinsics could not be written or read back (the
    /// message of the `rig` crate already names the file).
    #[error(transparent)]
    Rig {
        /// The rig crate's error.
        #[from]
        source: rig::RigError,
    },
}

impl DatasetError {
    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        DatasetError::Invalid {
            what: what.into(),
            reason: reason.into(),
        }
    }

    pub(crate) fn opencv(action: impl Into<String>, error: opencv::Error) -> Self {
        DatasetError::OpenCv {
            action: action.into(),
            message: error.to_string(),
        }
    }
}
