//! One small error enum per operation (iceoryx2 style). Variants name the
//! service involved and carry iceoryx2's own reason as text, so that a
//! message is actionable without a debugger; no iceoryx2 type leaks out.

use core::fmt;

use crate::signal::TerminationSignal;

macro_rules! impl_error {
    ($t:ty) => {
        impl std::error::Error for $t {}
    };
}

/// [`crate::CoordinatorPorts::create`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CreateError {
    /// `n` is 0 or larger than [`crate::MAX_AGENTS`].
    InvalidAgentCount {
        /// The rejected count.
        n: usize,
    },
    /// The iceoryx2 node could not be created.
    Node {
        /// iceoryx2's reason.
        cause: String,
    },
    /// The service already exists in this namespace: another coordinator
    /// runs (or ran and was killed without cleanup) with the same run id.
    AlreadyExists {
        /// Service name.
        service: String,
    },
    /// A service could not be created.
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// A port of a created service could not be created (with
    /// `UnableToCreatePortTag` usually the fd limit: see [`crate::raise_fd_limit`]).
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

impl fmt::Display for CreateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CreateError::InvalidAgentCount { n } => write!(
                f,
                "invalid agent count {n}: must be 1..={}",
                crate::MAX_AGENTS
            ),
            CreateError::Node { cause } => write!(f, "cannot create iceoryx2 node: {cause}"),
            CreateError::AlreadyExists { service } => write!(
                f,
                "service \"{service}\" already exists: another coordinator uses this run id"
            ),
            CreateError::Service { service, cause } => {
                write!(f, "cannot create service \"{service}\": {cause}")
            }
            CreateError::Port { service, cause } => {
                write!(f, "cannot create a port of \"{service}\": {cause}")
            }
        }
    }
}
impl_error!(CreateError);

/// [`crate::AgentPorts::open`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OpenError {
    /// `agent >= n`, or `n` is 0 or larger than [`crate::MAX_AGENTS`].
    InvalidAgent {
        /// The agent index.
        agent: usize,
        /// The agent count.
        n: usize,
    },
    /// The iceoryx2 node could not be created.
    Node {
        /// iceoryx2's reason.
        cause: String,
    },
    /// A service does not exist (yet): the coordinator has not created the
    /// run, or the namespace is wrong. [`crate::AgentPorts::open_timeout`] retries this.
    ServiceMissing {
        /// Service name.
        service: String,
    },
    /// The service exists but is incompatible (payload type, version or
    /// sizing: e.g. created for fewer agents).
    Incompatible {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// Another process already owns this agent's plan publisher or wake
    /// listener (a second agent `i`, or a dead one not yet cleaned up).
    AgentAlreadyAttached {
        /// The agent index.
        agent: usize,
    },
    /// Every plan slot of this agent's blackboard is held by a SIGKILLed
    /// predecessor (iceoryx2 0.10 never gives a dead writer's entry back,
    /// so each restart after a SIGKILL takes the next of
    /// [`crate::PLAN_SLOTS`] slots): the agent cannot rejoin this run.
    NoPlanSlot {
        /// The agent index.
        agent: usize,
        /// Number of slots, all held.
        slots: usize,
    },
    /// Any other failure to open a service.
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// A port could not be created.
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// The hello could not be sent.
    Hello(PublishError),
}

impl fmt::Display for OpenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OpenError::InvalidAgent { agent, n } => {
                write!(f, "invalid agent index {agent} for {n} agents")
            }
            OpenError::Node { cause } => write!(f, "cannot create iceoryx2 node: {cause}"),
            OpenError::ServiceMissing { service } => write!(
                f,
                "service \"{service}\" does not exist: is the coordinator of this run id up?"
            ),
            OpenError::Incompatible { service, cause } => {
                write!(f, "service \"{service}\" is incompatible: {cause}")
            }
            OpenError::AgentAlreadyAttached { agent } => write!(
                f,
                "agent {agent} is already attached by another process (or a dead one not yet cleaned up)"
            ),
            OpenError::NoPlanSlot { agent, slots } => write!(
                f,
                "agent {agent}: all {slots} plan slots are held by killed predecessors; it cannot rejoin this run"
            ),
            OpenError::Service { service, cause } => {
                write!(f, "cannot open service \"{service}\": {cause}")
            }
            OpenError::Port { service, cause } => {
                write!(f, "cannot create a port of \"{service}\": {cause}")
            }
            OpenError::Hello(e) => write!(f, "cannot send hello: {e}"),
        }
    }
}
impl_error!(OpenError);

/// Publishing a state broadcast or a plan failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PublishError {
    /// More agent entries than [`crate::MAX_AGENTS`] were given.
    TooManyAgents {
        /// The given count.
        len: usize,
    },
    /// No sample could be loaned (all loaned or the data segment is exhausted).
    Loan {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// The sample could not be delivered.
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

impl fmt::Display for PublishError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PublishError::TooManyAgents { len } => write!(
                f,
                "{len} agent entries do not fit a broadcast of at most {}",
                crate::MAX_AGENTS
            ),
            PublishError::Loan { service, cause } => {
                write!(f, "cannot loan a sample on \"{service}\": {cause}")
            }
            PublishError::Send { service, cause } => {
                write!(f, "cannot send on \"{service}\": {cause}")
            }
        }
    }
}
impl_error!(PublishError);

/// Waking a process failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NotifyError {
    /// The agent index is out of range (`>= n`) or is the caller itself.
    InvalidAgent {
        /// The agent index.
        agent: usize,
    },
    /// The notification could not be sent.
    Notify {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

impl fmt::Display for NotifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NotifyError::InvalidAgent { agent } => write!(f, "cannot wake agent {agent}"),
            NotifyError::Notify { service, cause } => {
                write!(f, "cannot notify \"{service}\": {cause}")
            }
        }
    }
}
impl_error!(NotifyError);

/// A blocking wait ended without data or timeout.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WaitError {
    /// SIGINT was received (now or earlier: the request is sticky). Exit the loop.
    Interrupt,
    /// SIGTERM was received (now or earlier: the request is sticky). Exit the loop.
    TerminationRequest,
    /// Reading the state broadcast failed.
    Receive(ReceiveError),
    /// The underlying event wait failed.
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

impl fmt::Display for WaitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WaitError::Interrupt => write!(f, "interrupted (SIGINT)"),
            WaitError::TerminationRequest => write!(f, "termination requested (SIGTERM)"),
            WaitError::Receive(e) => write!(f, "{e}"),
            WaitError::Internal { service, cause } => {
                write!(f, "waiting on \"{service}\" failed: {cause}")
            }
        }
    }
}
impl_error!(WaitError);

/// Receiving samples failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReceiveError {
    /// The agent is not subscribed to that plan service (see
    /// [`crate::AgentPorts::subscribe_plans_of`]).
    NotSubscribed {
        /// The agent index.
        agent: usize,
    },
    /// iceoryx2 failed to receive (e.g. too many samples held).
    Receive {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

impl fmt::Display for ReceiveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReceiveError::NotSubscribed { agent } => {
                write!(f, "not subscribed to the plans of agent {agent}")
            }
            ReceiveError::Receive { service, cause } => {
                write!(f, "cannot receive on \"{service}\": {cause}")
            }
        }
    }
}
impl_error!(ReceiveError);

/// [`crate::AgentPorts::subscribe_plans_of`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SubscribeError {
    /// The agent index is out of range (`>= n`) or is the caller itself.
    InvalidAgent {
        /// The agent index.
        agent: usize,
    },
    /// The plan service could not be opened.
    Service {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
    /// The subscriber could not be created (e.g. the service's subscriber limit).
    Port {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        cause: String,
    },
}

impl fmt::Display for SubscribeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SubscribeError::InvalidAgent { agent } => {
                write!(f, "cannot subscribe to the plans of agent {agent}")
            }
            SubscribeError::Service { service, cause } => {
                write!(f, "cannot open \"{service}\": {cause}")
            }
            SubscribeError::Port { service, cause } => {
                write!(f, "cannot subscribe to \"{service}\": {cause}")
            }
        }
    }
}
impl_error!(SubscribeError);

/// [`crate::CoordinatorPorts::wait_for_agents`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HelloError {
    /// Not every agent said hello before the timeout.
    Timeout {
        /// Agents attached.
        attached: usize,
        /// Agents expected.
        expected: usize,
        /// The first few missing agent indices.
        missing: Vec<usize>,
    },
    /// The wait ended (signal or internal failure).
    Wait(WaitError),
    /// Receiving the hellos failed.
    Receive(ReceiveError),
}

impl fmt::Display for HelloError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HelloError::Timeout {
                attached,
                expected,
                missing,
            } => write!(
                f,
                "only {attached} of {expected} agents attached before the timeout (missing e.g. {missing:?})"
            ),
            HelloError::Wait(e) => write!(f, "{e}"),
            HelloError::Receive(e) => write!(f, "{e}"),
        }
    }
}
impl_error!(HelloError);
