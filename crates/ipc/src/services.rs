//! Service names, event ids and the sizing the coordinator fixes for `n`.

/// The coordinator's state broadcast (publish-subscribe, [`crate::SwarmStateMsg`]).
pub const STATE_SERVICE: &str = "swarm/state";
/// The coordinator's wake-up event service (listener: the coordinator).
pub const WAKE_COORDINATOR_SERVICE: &str = "swarm/wake/coordinator";

/// Agent `i`'s plan service (publish-subscribe, [`crate::PlanMsg`], one publisher: agent `i`).
pub fn plan_service(i: usize) -> String {
    format!("swarm/plan/{i}")
}

/// Agent `i`'s wake-up event service (listener: agent `i`).
pub fn wake_service(i: usize) -> String {
    format!("swarm/wake/{i}")
}

/// On `swarm/wake/coordinator`, event id `j` (`0 <= j < n`): "agent `j`
/// woke you" (it published a plan). The coordinator drains by these ids.
pub const fn agent_event_id(j: usize) -> usize {
    j
}
/// On `swarm/wake/{i}`: "a member you may wait for published its plan".
pub const PLAN_EVENT_ID: usize = 0;
/// On `swarm/wake/{i}`: "the coordinator woke you" (a new state broadcast,
/// the stop command, or a liveness nudge).
pub const COORDINATOR_EVENT_ID: usize = 1;
/// On `swarm/wake/{i}`: "someone has just subscribed to your plans".
/// Internal to the ports: the woken agent refreshes its publisher's
/// connections, which delivers its latest plan (the history) to the new
/// subscriber; never surfaces to callers.
pub const RESYNC_EVENT_ID: usize = 2;
/// Largest event id of the agents' `swarm/wake/{i}` services.
///
/// Kept small on purpose: iceoryx2 0.10 keeps one atomic counter per event
/// id and swaps every one of them on each wait, so the id range is a
/// per-wake-up cost (514 ids cost ~5 us per wait here).
pub const AGENT_EVENT_ID_MAX: usize = RESYNC_EVENT_ID;

/// Extra ports/nodes every service admits beyond the swarm's own, for
/// observers such as `iox2 service subscribe` or a Python reader.
pub const SPARE: usize = 2;

/// The limits the coordinator creates every service with, for `n` agents.
///
/// iceoryx2's defaults (2 publishers, 8 subscribers, 20 nodes per pub-sub
/// service; 16 listeners/notifiers, 36 nodes per event service) break past
/// n = 8, and only the creator can set limits; openers merely use them.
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
    /// `swarm/plan/{i}`: 1 publisher (agent `i`; a second one is refused).
    pub plan_max_publishers: usize,
    /// `swarm/plan/{i}`: `n + SPARE` subscribers (coordinator + up to `n - 1` agents + observers).
    pub plan_max_subscribers: usize,
    /// `swarm/plan/{i}`: subscriber buffer 4 (a realtime coordinator may lag a few steps).
    pub plan_buffer: usize,
    /// `swarm/plan/{i}`: history 1 (a new subscriber gets the latest plan).
    pub plan_history: usize,
    /// `swarm/plan/{i}`: 2 borrowed samples (drain keeps one while taking the next).
    pub plan_max_borrowed: usize,
    /// `swarm/wake/*`: 1 listener (its owner).
    pub wake_max_listeners: usize,
    /// `swarm/wake/*`: `n + SPARE` notifiers (coordinator / agents + spare).
    pub wake_max_notifiers: usize,
    /// Every service: `n + 1 + SPARE` nodes (every process of the run + observers).
    pub max_nodes: usize,
    /// `swarm/wake/{i}`: largest event id ([`AGENT_EVENT_ID_MAX`]).
    pub agent_event_id_max: usize,
    /// `swarm/wake/coordinator`: largest event id, `n - 1` (one per agent).
    pub coordinator_event_id_max: usize,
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
            plan_max_publishers: 1,
            plan_max_subscribers: n + SPARE,
            plan_buffer: 4,
            plan_history: 1,
            plan_max_borrowed: 2,
            wake_max_listeners: 1,
            wake_max_notifiers: n + SPARE,
            max_nodes: n + 1 + SPARE,
            agent_event_id_max: AGENT_EVENT_ID_MAX,
            coordinator_event_id_max: n.saturating_sub(1),
        }
    }
}
