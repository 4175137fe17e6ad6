//! Errors for bad groom input and misuse.

use std::path::PathBuf;

/// Result alias for this crate.
pub type Result<T, E = GroomError> = std::result::Result<T, E>;

/// What went wrong reading, writing or validating a groom.
///
/// Every variant names what the user needs to find the problem: the file, and where it applies
/// the strand (curve index, 0-based) and the vertex (index within the strand, 0-based).
#[derive(Debug, thiserror::Error)]
pub enum GroomError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file's extension names no supported format, or the format cannot be written.
    #[error("{path}: {message}")]
    UnsupportedFormat {
        /// The file concerned.
        path: PathBuf,
        /// Which formats are supported for this operation.
        message: String,
    },
    /// The file is not a well-formed instance of its format (bad magic, truncated, bad syntax).
    #[error("{path}: {message}")]
    Malformed {
        /// The file concerned (empty when the groom did not come from a file).
        path: PathBuf,
        /// What is wrong, with a byte offset or line number where known.
        message: String,
    },
    /// The data is well-formed but not a valid groom (see [`Groom::validate`](crate::Groom::validate)).
    #[error("{}{message}", location(path, *strand, *vertex))]
    Invalid {
        /// The file concerned (empty when the groom did not come from a file).
        path: PathBuf,
        /// The strand (0-based curve index), where it applies.
        strand: Option<usize>,
        /// The vertex (0-based index within the strand), where it applies.
        vertex: Option<usize>,
        /// What is wrong.
        message: String,
    },
}

fn location(path: &std::path::Path, strand: Option<usize>, vertex: Option<usize>) -> String {
    let mut s = String::new();
    if !path.as_os_str().is_empty() {
        s.push_str(&format!("{}: ", path.display()));
    }
    match (strand, vertex) {
        (Some(c), Some(v)) => s.push_str(&format!("strand {c}, vertex {v}: ")),
        (Some(c), None) => s.push_str(&format!("strand {c}: ")),
        (None, Some(v)) => s.push_str(&format!("vertex {v}: ")),
        (None, None) => {}
    }
    s
}

impl GroomError {
    /// An [`GroomError::Invalid`] without a file (the caller attaches one with [`Self::in_file`]).
    pub fn invalid(
        strand: Option<usize>,
        vertex: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        GroomError::Invalid {
            path: PathBuf::new(),
            strand,
            vertex,
            message: message.into(),
        }
    }

    /// Attach the file path to an error that does not have one yet.
    pub fn in_file(self, file: &std::path::Path) -> Self {
        match self {
            GroomError::Invalid {
                path,
                strand,
                vertex,
                message,
            } if path.as_os_str().is_empty() => GroomError::Invalid {
                path: file.to_path_buf(),
                strand,
                vertex,
                message,
            },
            GroomError::Malformed { path, message } if path.as_os_str().is_empty() => {
                GroomError::Malformed {
                    path: file.to_path_buf(),
                    message,
                }
            }
            other => other,
        }
    }
}
