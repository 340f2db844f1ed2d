use std::path::PathBuf;

/// Everything that can be wrong with a rig or intrinsics file.
#[derive(Debug, thiserror::Error)]
pub enum RigError {
    /// The file could not be read at all.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML / YAML, or has fields of the wrong type.
    #[error("cannot parse {path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// The file parsed but describes something impossible or unsupported.
    #[error("{message}: {path}")]
    Invalid { path: PathBuf, message: String },
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl RigError {
    pub(crate) fn invalid(path: &std::path::Path, message: impl Into<String>) -> Self {
        RigError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}
