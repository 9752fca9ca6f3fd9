//! The message contract: fixed-layout `#[repr(C)]` payloads sent zero-copy.
//!
//! The byte layout of every type is documented in the crate-level table (see
//! the crate root); a unit test checks that table against `offset_of!`, and
//! compile-time asserts below pin sizes and alignments. Changing a field here
//! is a wire-format change: update the table, the type name version if the
//! meaning changes, and every foreign reader (Python `ctypes`, `iox2`).

use iceoryx2::prelude::ZeroCopySend;

/// Largest swarm a [`SwarmStateMsg`] can carry: the configuration's limit,
/// so the two cannot drift.
pub const MAX_AGENTS: usize = swarm_config::MAX_AGENTS;
/// Most obstacles a [`SwarmStateMsg`] can carry: the configuration's limit.
pub const MAX_OBSTACLES: usize = swarm_config::MAX_OBSTACLES;
/// Longest prediction horizon a [`PlanMsg`] can carry.
pub const MAX_HORIZON: usize = 8;
// Every horizon the configuration accepts fits in a plan message.
const _: () = assert!(swarm_config::MAX_HORIZON <= MAX_HORIZON);

/// `PlanMsg::step` value of the hello message an agent publishes on its plan
/// service once all its ports exist (see [`PlanMsg::hello`]).
pub const HELLO_STEP: u64 = u64::MAX;

/// `AgentStateMsg::status`: the agent is active.
pub const AGENT_ACTIVE: u8 = 0;
/// `AgentStateMsg::status`: the agent has failed (no longer plans).
pub const AGENT_FAILED: u8 = 1;

/// `AgentStateMsg::flags` bit: after publishing its plan for this step the
/// agent wakes the coordinator (it is a sink of the step's dependency graph:
/// no member waits for it, so the coordinator must be told).
pub const FLAG_WAKE_COORDINATOR: u8 = 1;
/// `AgentStateMsg::flags` bit: the agent sits on a serial stretch of the
/// step's dependency graph (its level and the one below hold one agent
/// each), so a core is likely idle: the members it waits for wake it early
/// (before they solve) and it busy-polls for their plans for a few tens of
/// microseconds before blocking, saving a blocking wake-up per level.
pub const FLAG_SPIN: u8 = 2;
/// Every defined `AgentStateMsg::flags` bit.
pub const FLAGS_KNOWN: u8 = FLAG_WAKE_COORDINATOR | FLAG_SPIN;
/// Number of `u64` words of [`AgentStateMsg::wake`] (one bit per agent).
pub const WAKE_WORDS: usize = MAX_AGENTS / 64;

/// `PlanMsg::status`: the local problem was solved.
pub const PLAN_SOLVED: u8 = 0;
/// `PlanMsg::status`: the local problem was infeasible; the plan is a fallback.
pub const PLAN_INFEASIBLE_FALLBACK: u8 = 1;
/// `PlanMsg::status` of a **waiting marker**, not a plan: realtime, the
/// agent is still waiting for members' plans past the step's cut-off, and
/// its plan of this step follows ([`crate::cutoff`]); no modes, no
/// predicted states, `released_ns` its stamp. Readers skip it.
pub const PLAN_WAITING: u8 = 2;

/// `SwarmStateMsg::command`: plan this step.
pub const COMMAND_PLAN: u32 = 0;
/// `SwarmStateMsg::command`: stop, the run is over.
pub const COMMAND_STOP: u32 = 1;

/// What the coordinator asks of the agents with one state broadcast.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Command {
    /// Plan this step ([`COMMAND_PLAN`]).
    Plan = COMMAND_PLAN,
    /// Stop: the run is over, exit cleanly ([`COMMAND_STOP`]).
    Stop = COMMAND_STOP,
}

impl Command {
    /// The wire value of this command.
    pub const fn as_u32(self) -> u32 {
        self as u32
    }

    /// Decodes a wire value; `None` for an unknown value.
    pub const fn from_u32(v: u32) -> Option<Command> {
        match v {
            COMMAND_PLAN => Some(Command::Plan),
            COMMAND_STOP => Some(Command::Stop),
            _ => None,
        }
    }
}

/// One agent's entry in the coordinator's state broadcast.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("swarm::AgentStateMsg")]
#[repr(C)]
pub struct AgentStateMsg {
    /// Measured state `[px, py, pz, phi, theta, psi]`.
    pub state: [f64; 6],
    /// Mode sequence of the previous applied plan (mode indices, `0` = none).
    pub last_modes: [u8; MAX_HORIZON],
    /// [`AGENT_ACTIVE`] or [`AGENT_FAILED`].
    pub status: u8,
    /// Bit set: [`FLAG_WAKE_COORDINATOR`], [`FLAG_SPIN`]; other bits zero.
    pub flags: u8,
    /// Explicit padding, always zero.
    pub _pad: [u8; 6],
    /// The agents this agent wakes once it has published its plan for this
    /// step (bit `j % 64` of word `j / 64` = agent `j`): the members that
    /// wait for its plan and are due right after it in the dependency order
    /// (SPEC §3). Computed by the coordinator from the same clusters and
    /// ranks the agents compute; a schedule, never trusted for correctness
    /// (an agent always re-checks every plan it waits for).
    pub wake: [u64; WAKE_WORDS],
}

/// One obstacle's entry in the coordinator's state broadcast: a sphere and
/// its centre's velocity at step k (`docs/robustness.md`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("swarm::ObstacleMsg")]
#[repr(C)]
pub struct ObstacleMsg {
    /// Centre (m).
    pub centre: [f64; 3],
    /// Velocity of the centre (m/s).
    pub velocity: [f64; 3],
    /// Radius (m), > 0.
    pub radius: f64,
    /// Explicit padding, always zero.
    pub _pad: u64,
}

impl ObstacleMsg {
    /// An all-zero entry.
    pub const ZERO: ObstacleMsg = ObstacleMsg {
        centre: [0.0; 3],
        velocity: [0.0; 3],
        radius: 0.0,
        _pad: 0,
    };
}

impl Default for ObstacleMsg {
    fn default() -> Self {
        Self::ZERO
    }
}

/// The coordinator's state broadcast of one step (service `swarm/state`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("swarm::SwarmStateMsg")]
#[repr(C)]
pub struct SwarmStateMsg {
    /// Step index `k`.
    pub step: u64,
    /// Number of agents `n`; only `agents[..n_agents]` is meaningful.
    pub n_agents: u32,
    /// Prediction horizon `N` the agents plan with this step.
    pub horizon: u32,
    /// [`COMMAND_PLAN`] or [`COMMAND_STOP`].
    pub command: u32,
    /// Number of obstacles; only `obstacles[..n_obstacles]` is meaningful
    /// (0 without obstacles: this word was zero padding before them).
    pub n_obstacles: u32,
    /// Realtime clock: the step's plan cut-off, CLOCK_MONOTONIC nanoseconds
    /// of the coordinator's host ([`crate::cutoff`]): a plan of this step
    /// stamped ([`PlanMsg::published_ns`]) at or after it is a deadline
    /// miss, and an agent waiting for a member's plan stops waiting shortly
    /// after it. `0` = no cut-off (lockstep, and step 0).
    pub cutoff_ns: u64,
    /// Every agent's state; entries at and beyond `n_agents` are zero.
    pub agents: [AgentStateMsg; MAX_AGENTS],
    /// The obstacles at step k; entries at and beyond `n_obstacles` are zero.
    pub obstacles: [ObstacleMsg; MAX_OBSTACLES],
}

/// One agent's plan for one step: the value in one slot ([`crate::PLAN_SLOTS`])
/// of the blackboard service `swarm/plan/{i}`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("swarm::PlanMsg")]
#[repr(C)]
pub struct PlanMsg {
    /// Step index `k` the plan is for ([`HELLO_STEP`] for the hello).
    pub step: u64,
    /// Index of the agent that planned.
    pub agent: u32,
    /// Number of meaningful entries of `modes` and `predicted`.
    pub horizon: u32,
    /// [`PLAN_SOLVED`] or [`PLAN_INFEASIBLE_FALLBACK`].
    pub status: u8,
    /// Planned mode sequence (mode indices, `0` = none).
    pub modes: [u8; MAX_HORIZON],
    /// Cluster members whose plan the agent waited for but could not read
    /// (iceoryx2 refused it a reader: every slot taken, e.g. by another
    /// process of the user, or no file descriptor left); it planned with
    /// them held still at their measured position instead. Saturates at
    /// 255. 0 in an undegraded plan.
    pub unread: u8,
    /// Explicit padding, always zero.
    pub _pad: [u8; 2],
    /// Process id of the agent process that wrote the plan (stamped by
    /// [`crate::AgentPorts::publish_plan`]); `0` in the blackboard's initial
    /// value: no agent process has written yet. A new pid for the same
    /// agent is a restarted process.
    pub pid: u32,
    /// Wall time of the local solve in seconds.
    pub solve_time_s: f64,
    /// Optimal local cost.
    pub cost: f64,
    /// The measured state the plan starts from.
    pub state: [f64; 6],
    /// Predicted states `x(k+1) .. x(k+horizon)`.
    pub predicted: [[f64; 6]; MAX_HORIZON],
    /// CLOCK_MONOTONIC nanoseconds, in the coordinator's time base
    /// ([`crate::cutoff`]), taken right before the plan was published; `0`
    /// when not stamped (hello, waiting marker).
    pub published_ns: u64,
    /// Same clock: when the agent received the broadcast of this step; `0`
    /// when not stamped.
    pub woken_ns: u64,
    /// Same clock: when the agent, still waiting for members past the
    /// cut-off, published its waiting marker ([`PLAN_WAITING`]) for this
    /// step; `0` when it published none.
    pub released_ns: u64,
}

// ---- compile-time layout pins (the crate doc table is checked by a test) ----
const _: () = assert!(core::mem::size_of::<AgentStateMsg>() == 96);
const _: () = assert!(core::mem::align_of::<AgentStateMsg>() == 8);
const _: () = assert!(core::mem::size_of::<ObstacleMsg>() == 64);
const _: () = assert!(core::mem::align_of::<ObstacleMsg>() == 8);
const _: () =
    assert!(core::mem::size_of::<SwarmStateMsg>() == 32 + 96 * MAX_AGENTS + 64 * MAX_OBSTACLES);
const _: () = assert!(core::mem::size_of::<SwarmStateMsg>() == 25120);
const _: () = assert!(core::mem::align_of::<SwarmStateMsg>() == 8);
const _: () = assert!(core::mem::size_of::<PlanMsg>() == 504);
const _: () = assert!(core::mem::align_of::<PlanMsg>() == 8);
// The state type must stay the model's state type.
const _: fn(swarm_model::State) -> [f64; 6] = |x| x;

impl AgentStateMsg {
    /// An all-zero entry (active, no previous modes).
    pub const ZERO: AgentStateMsg = AgentStateMsg {
        state: [0.0; 6],
        last_modes: [0; MAX_HORIZON],
        status: AGENT_ACTIVE,
        flags: 0,
        _pad: [0; 6],
        wake: [0; WAKE_WORDS],
    };

    /// An entry with the given state, previous modes and status (padding,
    /// flags and wake set zeroed).
    pub const fn new(state: [f64; 6], last_modes: [u8; MAX_HORIZON], status: u8) -> Self {
        AgentStateMsg {
            state,
            last_modes,
            status,
            flags: 0,
            _pad: [0; 6],
            wake: [0; WAKE_WORDS],
        }
    }

    /// Adds agent `j` (< [`MAX_AGENTS`]) to the wake set; larger `j` is ignored.
    pub fn add_wake(&mut self, j: usize) {
        if j < MAX_AGENTS {
            self.wake[j / 64] |= 1u64 << (j % 64);
        }
    }

    /// The agents of the wake set, ascending.
    pub fn wakes(&self) -> impl Iterator<Item = usize> + '_ {
        self.wake.iter().enumerate().flat_map(|(w, &bits)| {
            (0..64)
                .filter(move |b| bits >> b & 1 == 1)
                .map(move |b| w * 64 + b)
        })
    }

    /// True when [`FLAG_SPIN`] is set.
    pub const fn spins(&self) -> bool {
        self.flags & FLAG_SPIN != 0
    }

    /// True when [`FLAG_WAKE_COORDINATOR`] is set.
    pub const fn wakes_coordinator(&self) -> bool {
        self.flags & FLAG_WAKE_COORDINATOR != 0
    }

    /// True when every float of the entry is finite.
    pub fn is_finite(&self) -> bool {
        self.state.iter().all(|v| v.is_finite())
    }
}

impl Default for AgentStateMsg {
    fn default() -> Self {
        Self::ZERO
    }
}

impl SwarmStateMsg {
    /// An all-zero broadcast (step 0, no agents, command plan).
    pub const ZERO: SwarmStateMsg = SwarmStateMsg {
        step: 0,
        n_agents: 0,
        horizon: 0,
        command: COMMAND_PLAN,
        n_obstacles: 0,
        cutoff_ns: 0,
        agents: [AgentStateMsg::ZERO; MAX_AGENTS],
        obstacles: [ObstacleMsg::ZERO; MAX_OBSTACLES],
    };

    /// The decoded command; `None` for an unknown wire value.
    pub const fn command(&self) -> Option<Command> {
        Command::from_u32(self.command)
    }

    /// True when the command is [`COMMAND_STOP`].
    pub const fn is_stop(&self) -> bool {
        self.command == COMMAND_STOP
    }

    /// The meaningful agent entries, `agents[..min(n_agents, MAX_AGENTS)]`.
    pub fn active_agents(&self) -> &[AgentStateMsg] {
        &self.agents[..(self.n_agents as usize).min(MAX_AGENTS)]
    }

    /// The meaningful obstacle entries, `obstacles[..min(n_obstacles, MAX_OBSTACLES)]`.
    pub fn active_obstacles(&self) -> &[ObstacleMsg] {
        &self.obstacles[..(self.n_obstacles as usize).min(MAX_OBSTACLES)]
    }

    /// True when every float of every meaningful entry is finite.
    pub fn is_finite(&self) -> bool {
        self.active_agents().iter().all(AgentStateMsg::is_finite)
            && self.active_obstacles().iter().all(|o| {
                o.centre.iter().chain(&o.velocity).all(|v| v.is_finite()) && o.radius.is_finite()
            })
    }
}

impl Default for SwarmStateMsg {
    fn default() -> Self {
        Self::ZERO
    }
}

impl PlanMsg {
    /// An all-zero plan (step 0, agent 0, solved, no modes).
    pub const ZERO: PlanMsg = PlanMsg {
        step: 0,
        agent: 0,
        horizon: 0,
        status: PLAN_SOLVED,
        modes: [0; MAX_HORIZON],
        unread: 0,
        _pad: [0; 2],
        pid: 0,
        solve_time_s: 0.0,
        cost: 0.0,
        state: [0.0; 6],
        predicted: [[0.0; 6]; MAX_HORIZON],
        published_ns: 0,
        woken_ns: 0,
        released_ns: 0,
    };

    /// The hello an agent writes on `swarm/plan/{agent}` once its ports
    /// exist: all zero except `step = HELLO_STEP`, `agent` (and `pid`, which
    /// the ports stamp).
    pub const fn hello(agent: u32) -> PlanMsg {
        let mut p = PlanMsg::ZERO;
        p.step = HELLO_STEP;
        p.agent = agent;
        p
    }

    /// True for the hello message ([`HELLO_STEP`]).
    pub const fn is_hello(&self) -> bool {
        self.step == HELLO_STEP
    }

    /// True for a waiting marker ([`PLAN_WAITING`]): no plan.
    pub const fn is_waiting_marker(&self) -> bool {
        self.status == PLAN_WAITING && !self.is_hello()
    }

    /// True when every float of the plan is finite.
    pub fn is_finite(&self) -> bool {
        self.solve_time_s.is_finite()
            && self.cost.is_finite()
            && self.state.iter().all(|v| v.is_finite())
            && self.predicted.iter().flatten().all(|v| v.is_finite())
    }
}

impl Default for PlanMsg {
    fn default() -> Self {
        Self::ZERO
    }
}

/// The stable iceoryx2 type name of a payload (what foreign readers must match).
pub fn type_name_of<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `type_name` is an unsafe fn only because implementors promise a
    // unique name; calling it has no preconditions.
    unsafe { <T as ZeroCopySend>::type_name() }
}
