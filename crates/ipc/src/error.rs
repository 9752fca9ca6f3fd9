//! One small error enum per operation (iceoryx2 style). Variants name the
//! service involved and carry iceoryx2's own reason as text, so that a
//! message is actionable without a debugger; no iceoryx2 type leaks out.
//! A variant that wraps another error is that error (`transparent`), or
//! shows its message in its own (`OpenError::Hello`).

use crate::signal::TerminationSignal;

/// [`crate::CoordinatorPorts::create`] failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CreateError {
    /// `n` is 0 or larger than [`crate::MAX_AGENTS`].
    #[error("invalid agent count {n}: must be 1..={}", crate::MAX_AGENTS)]
    InvalidAgentCount {
        /// The rejected count.
        n: usize,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create iceoryx2 node: {cause}")]
    Node {
        /// iceoryx2's reason.
        cause: String,
    },
    /// The service already exists in this namespace: another coordinator
    /// runs (or ran and was killed without cleanup) with the same run id.
    #[error("service \"{service}\" already exists: another coordinator uses this run id")]
    AlreadyExists {
        /// Service name.
        service: String,
    },
    /// A service could not be created.
    #[error("cannot create service \"{service}\": {cause}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// A port of a created service could not be created (with
    /// `UnableToCreatePortTag` usually the fd limit: see [`crate::raise_fd_limit`]).
    #[error("cannot create a port of \"{service}\": {cause}")]
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

/// [`crate::AgentPorts::open`] failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OpenError {
    /// `agent >= n`, or `n` is 0 or larger than [`crate::MAX_AGENTS`].
    #[error("invalid agent index {agent} for {n} agents")]
    InvalidAgent {
        /// The agent index.
        agent: usize,
        /// The agent count.
        n: usize,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create iceoryx2 node: {cause}")]
    Node {
        /// iceoryx2's reason.
        cause: String,
    },
    /// A service does not exist (yet): the coordinator has not created the
    /// run, or the namespace is wrong. [`crate::AgentPorts::open_timeout`] retries this.
    #[error("service \"{service}\" does not exist: is the coordinator of this run id up?")]
    ServiceMissing {
        /// Service name.
        service: String,
    },
    /// The service exists but is incompatible (payload type, version or
    /// sizing: e.g. created for fewer agents).
    #[error("service \"{service}\" is incompatible: {cause}")]
    Incompatible {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// Another process already owns this agent's plan publisher or wake
    /// listener (a second agent `i`, or a dead one not yet cleaned up).
    #[error(
        "agent {agent} is already attached by another process (or a dead one not yet cleaned up)"
    )]
    AgentAlreadyAttached {
        /// The agent index.
        agent: usize,
    },
    /// Every plan slot of this agent's blackboard is held by a SIGKILLed
    /// predecessor (iceoryx2 0.10 never gives a dead writer's entry back,
    /// so each restart after a SIGKILL takes the next of
    /// [`crate::PLAN_SLOTS`] slots): the agent cannot rejoin this run.
    #[error("agent {agent}: all {slots} plan slots are held by killed predecessors; it cannot rejoin this run")]
    NoPlanSlot {
        /// The agent index.
        agent: usize,
        /// Number of slots, all held.
        slots: usize,
    },
    /// Any other failure to open a service.
    #[error("cannot open service \"{service}\": {cause}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// A port could not be created.
    #[error("cannot create a port of \"{service}\": {cause}")]
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// The hello could not be sent.
    #[error("cannot send hello: {0}")]
    Hello(PublishError),
}

/// Publishing a state broadcast or a plan failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PublishError {
    /// More agent entries than [`crate::MAX_AGENTS`] were given.
    #[error(
        "{len} agent entries do not fit a broadcast of at most {}",
        crate::MAX_AGENTS
    )]
    TooManyAgents {
        /// The given count.
        len: usize,
    },
    /// No sample could be loaned (all loaned or the data segment is exhausted).
    #[error("cannot loan a sample on \"{service}\": {cause}")]
    Loan {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// The sample could not be delivered.
    #[error("cannot send on \"{service}\": {cause}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

/// Waking a process failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NotifyError {
    /// The agent index is out of range (`>= n`) or is the caller itself.
    #[error("cannot wake agent {agent}")]
    InvalidAgent {
        /// The agent index.
        agent: usize,
    },
    /// The notification could not be sent.
    #[error("cannot notify \"{service}\": {cause}")]
    Notify {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

/// A blocking wait ended without data or timeout.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WaitError {
    /// SIGINT was received (now or earlier: the request is sticky). Exit the loop.
    #[error("interrupted (SIGINT)")]
    Interrupt,
    /// SIGTERM was received (now or earlier: the request is sticky). Exit the loop.
    #[error("termination requested (SIGTERM)")]
    TerminationRequest,
    /// Reading the state broadcast failed.
    #[error(transparent)]
    Receive(ReceiveError),
    /// The underlying event wait failed.
    #[error("waiting on \"{service}\" failed: {cause}")]
    Internal {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

impl WaitError {
    /// True for [`WaitError::Interrupt`] and [`WaitError::TerminationRequest`].
    pub fn is_termination(&self) -> bool {
        matches!(self, WaitError::Interrupt | WaitError::TerminationRequest)
    }

    /// The termination request recorded by the signal handler
    /// ([`crate::signal`]), as a wait's error; `None` without one. For
    /// transports outside this crate, whose waits must end the same way.
    pub fn termination() -> Option<WaitError> {
        crate::signal::termination_requested().map(WaitError::from_signal)
    }

    pub(crate) fn from_signal(s: TerminationSignal) -> Self {
        match s {
            TerminationSignal::Interrupt => WaitError::Interrupt,
            TerminationSignal::Terminate => WaitError::TerminationRequest,
        }
    }
}

/// Receiving samples failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReceiveError {
    /// The agent has no reader of that plan board (see
    /// [`crate::AgentPorts::open_plan_reader`]).
    #[error("no reader of the plans of agent {agent}")]
    NoReader {
        /// The agent index.
        agent: usize,
    },
    /// iceoryx2 failed to receive (e.g. too many samples held).
    #[error("cannot receive on \"{service}\": {cause}")]
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

/// [`crate::AgentPorts::open_plan_reader`] failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OpenReaderError {
    /// The agent index is out of range (`>= n`) or is the caller itself.
    #[error("cannot open a reader of the plans of agent {agent}")]
    InvalidAgent {
        /// The agent index.
        agent: usize,
    },
    /// The plan service could not be opened.
    #[error("cannot open \"{service}\": {cause}")]
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// The reader could not be created (e.g. every reader slot taken).
    #[error("cannot open a reader of \"{service}\": {cause}")]
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

/// [`crate::CoordinatorPorts::wait_for_agents`] failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HelloError {
    /// Not every agent said hello before the timeout.
    #[error("only {attached} of {expected} agents attached before the timeout (missing e.g. {missing:?})")]
    Timeout {
        /// Agents attached.
        attached: usize,
        /// Agents expected.
        expected: usize,
        /// The first few missing agent indices.
        missing: Vec<usize>,
    },
    /// The wait ended (signal or internal failure).
    #[error(transparent)]
    Wait(WaitError),
    /// Receiving the hellos failed.
    #[error(transparent)]
    Receive(ReceiveError),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_values_and_wrapped_errors_read_as_themselves() {
        let r = ReceiveError::Receive {
            service: "s".into(),
            cause: "c".into(),
        };
        assert_eq!(r.to_string(), "cannot receive on \"s\": c");
        assert_eq!(WaitError::Receive(r.clone()).to_string(), r.to_string());
        assert_eq!(HelloError::Receive(r.clone()).to_string(), r.to_string());
        assert_eq!(
            CreateError::InvalidAgentCount { n: 0 }.to_string(),
            format!("invalid agent count 0: must be 1..={}", crate::MAX_AGENTS)
        );
        let hello = OpenError::Hello(PublishError::TooManyAgents { len: 9 });
        assert_eq!(
            hello.to_string(),
            format!(
                "cannot send hello: 9 agent entries do not fit a broadcast of at most {}",
                crate::MAX_AGENTS
            )
        );
    }
}
