//! Why a view could not be made.

use std::io;
use std::path::PathBuf;

/// Why `swarm view` (or the automatic view at the end of a run) failed.
/// Every variant names the file or directory concerned.
/// [`ViewError::is_bad_input`] tells bad input (exit 2) from a runtime
/// failure (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The directory does not exist (or is not a directory).
    #[error("{0}: no such directory")]
    NoDirectory(PathBuf),
    /// Neither a run directory (`summary.json`) nor an experiment directory
    /// (`runs/`); an empty directory is this.
    #[error("{0}: not a run directory (no summary.json) nor an experiment directory (no runs/)")]
    NotARunDirectory(PathBuf),
    /// A run directory without `trajectory.bin`.
    #[error("{0}: no such file; the replay needs the run's trajectory")]
    MissingFile(PathBuf),
    /// An experiment directory none of whose runs has a `trajectory.bin`.
    #[error("{0}: no run under it has a trajectory.bin to replay")]
    NoRuns(PathBuf),
    /// An input file exists but holds data that cannot be replayed
    /// (undecodable, inconsistent, non-finite).
    #[error("{path}: bad data: {message}")]
    BadData {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A flag of the view is out of range.
    #[error("{0}")]
    BadOption(String),
    /// The file system refused (reading or writing).
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The animation could not be drawn or encoded.
    #[error("{path}: drawing failed: {message}")]
    Draw {
        /// The output file.
        path: PathBuf,
        /// The drawing library's message.
        message: String,
    },
}

impl ViewError {
    /// Whether the user's input is at fault (exit 2): everything but a file
    /// system failure or a drawing failure.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, ViewError::Io { .. } | ViewError::Draw { .. })
    }

    /// Classify an error of a `swarm_output` reader: `InvalidData` is bad
    /// content, `NotFound` a missing file, anything else the file system.
    pub(crate) fn from_read(path: PathBuf, e: io::Error) -> ViewError {
        match e.kind() {
            io::ErrorKind::NotFound => ViewError::MissingFile(path),
            io::ErrorKind::InvalidData | io::ErrorKind::UnexpectedEof => {
                let msg = e.to_string();
                let prefix = format!("{}: ", path.display());
                let message = msg.strip_prefix(&prefix).map(str::to_string).unwrap_or(msg);
                ViewError::BadData { path, message }
            }
            _ => ViewError::Io { path, source: e },
        }
    }

    pub(crate) fn bad(path: impl Into<PathBuf>, message: impl Into<String>) -> ViewError {
        ViewError::BadData {
            path: path.into(),
            message: message.into(),
        }
    }
}
