use std::path::Path;

use crate::CameraError;

/// OpenCV's Rust API takes paths as `&str`; a non-UTF-8 path becomes an error
/// instead of a lossy conversion that would open a different file.
pub(crate) fn opencv_path(path: &Path) -> Result<&str, CameraError> {
    path.to_str().ok_or_else(|| CameraError::NonUtf8Path {
        path: path.to_path_buf(),
    })
}
