//! Service names and the sizing the coordinator fixes for `n`.

/// The coordinator's state broadcast (publish-subscribe, [`crate::SwarmStateMsg`]).
pub const STATE_SERVICE: &str = "swarm/state";
/// The run's wake board (not an iceoryx2 service: the shared-memory
/// segment `/dev/shm/<prefix>wake_board`, see [`crate::wake_board`]); the
/// name errors give it.
pub const WAKE_BOARD: &str = "wake_board";

/// Agent `i`'s plan service: a blackboard with [`PLAN_SLOTS`] entries,
/// keys `0..PLAN_SLOTS` (`u64`), values [`crate::PlanMsg`]; one writer:
/// agent `i`, which writes one slot (see [`PLAN_SLOTS`]).
pub fn plan_service(i: usize) -> String {
    format!("swarm/plan/{i}")
}

/// Entries ("slots") of every `swarm/plan/{i}` blackboard. An agent
/// process writes the first slot it can acquire; iceoryx2 0.10 never gives
/// a SIGKILLed writer's entry back (dead-node cleanup frees the writer
/// port, not the entry), so a restarted agent takes the next one. The
/// current plan is in the highest slot ever written: a slot is only
/// acquired when every lower one is held, and only one writer exists at a
/// time. Seven restarts after a SIGKILL per agent and run; the eighth
/// fails with [`crate::OpenError::NoPlanSlot`].
pub const PLAN_SLOTS: u64 = 8;

/// Extra ports/nodes every service admits beyond the swarm's own, for
/// observers such as `iox2 service subscribe` or a Python reader.
pub const SPARE: usize = 2;

/// The limits the coordinator creates every service with, for `n` agents.
///
/// iceoryx2's defaults (2 publishers, 8 subscribers, 20 nodes per pub-sub
/// service) break past n = 8, and only the creator can set limits; openers
/// merely use them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sizing {
    /// Number of agents.
    pub n: usize,
    /// `swarm/state`: 1 publisher (the coordinator).
    pub state_max_publishers: usize,
    /// `swarm/state`: `n + SPARE` subscribers (every agent + observers).
    pub state_max_subscribers: usize,
    /// `swarm/state`: subscriber buffer 2 (an agent skips to the newest).
    pub state_buffer: usize,
    /// `swarm/state`: history 1 (a late subscriber gets the current broadcast).
    pub state_history: usize,
    /// `swarm/state`: 4 borrowed samples (a caller may hold 2 while draining).
    pub state_max_borrowed: usize,
    /// `swarm/plan/{i}`: `n + SPARE` readers (coordinator + up to `n - 1`
    /// agents + observers). A blackboard has one writer (agent `i`; a
    /// second one is refused).
    pub plan_max_readers: usize,
    /// Every service: `n + 1 + SPARE` nodes (every process of the run + observers).
    pub max_nodes: usize,
}

impl Sizing {
    /// The sizing for `n` agents.
    pub const fn for_agents(n: usize) -> Sizing {
        Sizing {
            n,
            state_max_publishers: 1,
            state_max_subscribers: n + SPARE,
            state_buffer: 2,
            state_history: 1,
            state_max_borrowed: 4,
            plan_max_readers: n + SPARE,
            max_nodes: n + 1 + SPARE,
        }
    }
}
