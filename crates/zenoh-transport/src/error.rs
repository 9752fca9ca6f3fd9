//! Why a Zenoh session or a step of it failed.

use std::path::PathBuf;

/// Opening or using the run's Zenoh session failed.
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// An endpoint flag does not parse as a Zenoh endpoint.
    #[error("invalid {flag} {value:?}: {why}")]
    InvalidEndpoint {
        /// `--zenoh-listen` or `--zenoh-connect`.
        flag: &'static str,
        /// The value given.
        value: String,
        /// Zenoh's reason.
        why: String,
    },
    /// The flags do not make a session (e.g. a client without an endpoint).
    #[error("invalid Zenoh session: {0}")]
    InvalidSettings(String),
    /// No key file, or one that is not a key.
    #[error("invalid --zenoh-key-file {}: {why}", path.display())]
    KeyFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The run id cannot name key expressions.
    #[error("{0}")]
    RunId(#[from] swarm_ipc::NamespaceError),
    /// The session could not be opened (e.g. the listen port is taken).
    #[error("cannot open the Zenoh session: {0}")]
    Open(String),
    /// Declaring a publisher, subscriber, queryable or token failed.
    #[error("cannot declare {what} on {key}: {why}")]
    Declare {
        /// What was declared.
        what: &'static str,
        /// Its key expression.
        key: String,
        /// Zenoh's reason.
        why: String,
    },
    /// Another coordinator of this run id is alive (or starting) on the network.
    #[error("another coordinator of run {run_id} is alive or starting (its liveliness token {key} exists): refusing to run beside it")]
    CoordinatorAlive {
        /// The run id.
        run_id: String,
        /// The token seen.
        key: String,
    },
    /// The coordinator did not appear in time.
    #[error("no coordinator of run {run_id} within {seconds} s (looked for its liveliness token {key} through {endpoints})")]
    NoCoordinator {
        /// The run id.
        run_id: String,
        /// The token looked for.
        key: String,
        /// Seconds waited.
        seconds: f64,
        /// The connect endpoints.
        endpoints: String,
    },
    /// The agent index or swarm size is out of range.
    #[error("invalid agent {agent} of a swarm of {n}")]
    InvalidAgent {
        /// The index.
        agent: usize,
        /// The swarm size.
        n: usize,
    },
}

impl ZenohError {
    /// True when the user's input is wrong (exit status 2), not the run.
    pub fn is_invalid_input(&self) -> bool {
        matches!(
            self,
            ZenohError::InvalidEndpoint { .. }
                | ZenohError::InvalidSettings(_)
                | ZenohError::KeyFile { .. }
                | ZenohError::RunId(_)
                | ZenohError::InvalidAgent { .. }
        )
    }
}

/// Maps Zenoh's failure to declare `what` on `key` to [`ZenohError::Declare`].
pub(crate) fn declare_err<'a>(
    what: &'static str,
    key: &'a str,
) -> impl FnOnce(zenoh::Error) -> ZenohError + 'a {
    move |e| ZenohError::Declare {
        what,
        key: key.to_string(),
        why: e.to_string(),
    }
}
