//! What a failed command means for its caller (SPEC §6), shared by every
//! binary's error type: 2 for bad input (nothing was written), 1 for a
//! runtime failure or an interruption.

/// Exit status for invalid input.
pub const EXIT_INVALID: u8 = 2;
/// Exit status for a runtime failure (and an interruption by a signal).
pub const EXIT_FAILURE: u8 = 1;

/// The kind of a command's failure, which fixes its exit status.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExitKind {
    /// Bad input: a flag, a configuration value, an output directory that
    /// holds something else. Nothing was written.
    Invalid,
    /// Something failed while running.
    Failed,
    /// SIGINT or SIGTERM.
    Terminated,
}

impl ExitKind {
    /// The process exit status of this kind.
    pub fn code(self) -> u8 {
        match self {
            ExitKind::Invalid => EXIT_INVALID,
            ExitKind::Failed | ExitKind::Terminated => EXIT_FAILURE,
        }
    }
}

/// An error that knows its [`ExitKind`] (every binary's top-level error).
pub trait HasExitKind {
    /// The kind of this failure.
    fn exit_kind(&self) -> ExitKind;

    /// The process exit status.
    fn exit_code(&self) -> u8 {
        self.exit_kind().code()
    }
}

/// Why a process of the swarm, an agent (`swarm_agent::AgentError`) or the
/// coordinator (`swarm_coordinator::CoordinatorError`), stopped before the
/// end of its run.
#[derive(Debug)]
pub enum ProcessError {
    /// Bad arguments or configuration.
    Invalid(String),
    /// The transport or the file system failed, or (an agent) the
    /// coordinator is gone.
    Failed(String),
    /// SIGINT/SIGTERM.
    Terminated,
}

impl HasExitKind for ProcessError {
    fn exit_kind(&self) -> ExitKind {
        match self {
            ProcessError::Invalid(_) => ExitKind::Invalid,
            ProcessError::Failed(_) => ExitKind::Failed,
            ProcessError::Terminated => ExitKind::Terminated,
        }
    }
}

impl std::fmt::Display for ProcessError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ProcessError::Invalid(m) | ProcessError::Failed(m) => f.write_str(m),
            ProcessError::Terminated => f.write_str("terminated by signal"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_is_2_everything_else_1() {
        assert_eq!(ExitKind::Invalid.code(), 2);
        assert_eq!(ExitKind::Failed.code(), 1);
        assert_eq!(ExitKind::Terminated.code(), 1);
    }
}
