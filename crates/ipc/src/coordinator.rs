//! The coordinator's ports.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{NodeBuilder, PortFactory};

use crate::common::*;
use crate::error::*;
use crate::msg::*;
use crate::namespace::RunNamespace;
use crate::services::*;
use crate::signal;
use crate::wake_board::{SliceEnd, WakeBoard};
use crate::woken::WokenSet;

/// Everything the coordinator talks through. It **creates** (never opens)
/// and sizes every service of the run for `n` agents ([`Sizing`]), so it must
/// exist before any agent starts; dropping it ends the run's services once
/// the agents have let go too.
///
/// Ports: the `swarm/state` publisher, one reader per `swarm/plan/{i}`,
/// and the run's [`WakeBoard`] (created here, first). Not `Send`: create
/// and use it on one thread.
pub struct CoordinatorPorts {
    n: usize,
    sizing: Sizing,
    state_pub: Pub<SwarmStateMsg>,
    plan_boards: Vec<PlanBoard>,
    board: WakeBoard,
    pending: Vec<PlanMsg>,
    woken: WokenSet,
    last_refresh: Instant,
    /// The obstacles every broadcast carries.
    obstacles: Vec<ObstacleMsg>,
    /// The plan cut-off every broadcast carries (0: none).
    cutoff_ns: u64,
    /// The run's namespace (dead agents, clean-up).
    ns: RunNamespace,
    // Keep the services themselves alive for the whole run.
    _state_service: PubSubFactory<SwarmStateMsg>,
    _plan_services: Vec<BoardFactory>,
    _node: IpcNode,
}

impl core::fmt::Debug for CoordinatorPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CoordinatorPorts")
            .field("n", &self.n)
            .field("attached", &self.attached_agents())
            .finish_non_exhaustive()
    }
}

/// The coordinator's view of one agent's plan blackboard.
struct PlanBoard {
    slots: PlanSlots,
    /// The pid of the last writer seen (0: none yet).
    pid: u32,
    /// Writer processes seen so far (hellos: a restart adds one).
    hellos: u32,
    /// The step of the last plan handed out (each plan is handed out once).
    taken: Option<u64>,
}

/// Creates agent `i`'s plan blackboard ([`PLAN_SLOTS`] entries, each
/// initially [`PlanMsg::ZERO`]: `pid` 0, nothing written) and the
/// coordinator's reader.
fn create_board(
    node: &IpcNode,
    i: usize,
    s: &Sizing,
) -> Result<(BoardFactory, PlanBoard), CreateError> {
    let name = plan_service(i);
    let mut builder = node
        .service_builder(&service_name(&name))
        .blackboard_creator::<u64>()
        .max_readers(s.plan_max_readers)
        .max_nodes(s.max_nodes);
    for k in 0..PLAN_SLOTS {
        builder = builder.add::<PlanMsg>(k, PlanMsg::ZERO);
    }
    let svc = builder.create().map_err(|e| match cause(e) {
        c if c == "AlreadyExists" => CreateError::AlreadyExists {
            service: name.clone(),
        },
        c => CreateError::Service {
            service: name.clone(),
            cause: c,
        },
    })?;
    let slots = PlanSlots::open(&svc).map_err(|cause| CreateError::Port {
        service: name.clone(),
        cause,
    })?;
    Ok((
        svc,
        PlanBoard {
            slots,
            pid: 0,
            hellos: 0,
            taken: None,
        },
    ))
}

/// How often [`CoordinatorPorts::wait_woken`] refreshes the state
/// publisher's connections (history for late subscribers).
const REFRESH_PERIOD: Duration = Duration::from_millis(5);

/// Limits of one publish-subscribe service (see [`Sizing`]).
struct PubSubLimits {
    publishers: usize,
    subscribers: usize,
    buffer: usize,
    history: usize,
    borrowed: usize,
    nodes: usize,
}

fn create_pubsub<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend>(
    node: &IpcNode,
    name: &str,
    l: &PubSubLimits,
) -> Result<PubSubFactory<T>, CreateError> {
    node.service_builder(&service_name(name))
        .publish_subscribe::<T>()
        .max_publishers(l.publishers)
        .max_subscribers(l.subscribers)
        .subscriber_max_buffer_size(l.buffer)
        .history_size(l.history)
        .subscriber_max_borrowed_samples(l.borrowed)
        .max_nodes(l.nodes)
        .enable_safe_overflow(true)
        .create()
        .map_err(|e| match cause(e) {
            c if c == "AlreadyExists" => CreateError::AlreadyExists {
                service: name.to_string(),
            },
            c => CreateError::Service {
                service: name.to_string(),
                cause: c,
            },
        })
}

impl CoordinatorPorts {
    /// Creates and sizes every service of the run for `n` agents
    /// (`1 <= n <= MAX_AGENTS`) in namespace `ns`, plus the coordinator's
    /// own ports. Needs ~11 file descriptors per agent: call
    /// [`crate::raise_fd_limit`] first for large `n`.
    pub fn create(ns: &RunNamespace, n: usize) -> Result<Self, CreateError> {
        if n == 0 || n > MAX_AGENTS {
            return Err(CreateError::InvalidAgentCount { n });
        }
        let s = Sizing::for_agents(n);
        // Stale resources of SIGKILLed processes of an earlier run with this id.
        ns.cleanup();
        let node = NodeBuilder::new()
            .name(&node_name("swarm-coordinator"))
            .config(ns.config())
            .create::<crate::common::Svc>()
            .map_err(|e| CreateError::Node { cause: cause(e) })?;

        let state_service = create_pubsub::<SwarmStateMsg>(
            &node,
            STATE_SERVICE,
            &PubSubLimits {
                publishers: s.state_max_publishers,
                subscribers: s.state_max_subscribers,
                buffer: s.state_buffer,
                history: s.state_history,
                borrowed: s.state_max_borrowed,
                nodes: s.max_nodes,
            },
        )?;
        // Right after the first service, which fails if another coordinator
        // of this run id is alive (so its board is never replaced), and
        // before the plan services every agent opens before the board.
        let board = WakeBoard::create(ns, n).map_err(|e| CreateError::Service {
            service: WAKE_BOARD.into(),
            cause: e.to_string(),
        })?;
        let state_pub = state_service
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(|e| CreateError::Port {
                service: STATE_SERVICE.into(),
                cause: cause(e),
            })?;

        let mut plan_services = Vec::with_capacity(n);
        let mut plan_boards = Vec::with_capacity(n);
        for i in 0..n {
            let (svc, plan_board) = create_board(&node, i, &s)?;
            plan_services.push(svc);
            plan_boards.push(plan_board);
        }
        signal::install_handler();
        Ok(CoordinatorPorts {
            n,
            sizing: s,
            state_pub,
            plan_boards,
            board,
            pending: Vec::new(),
            woken: WokenSet::new(n),
            last_refresh: Instant::now(),
            obstacles: Vec::new(),
            cutoff_ns: 0,
            ns: ns.clone(),
            _state_service: state_service,
            _plan_services: plan_services,
            _node: node,
        })
    }

    /// Number of agents the run was created for.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The run's namespace.
    pub fn namespace(&self) -> &RunNamespace {
        &self.ns
    }

    /// The limits the services were created with.
    pub fn sizing(&self) -> Sizing {
        self.sizing
    }

    /// Publishes the state broadcast of `step`, written in place into the
    /// loaned shared-memory sample (no serialisation): header fields,
    /// `agents` copied to `agents[..agents.len()]`, the rest and the padding
    /// zeroed, `n_agents = agents.len()`. Does not wake anyone: call
    /// [`CoordinatorPorts::wake_all`] next.
    pub fn publish_state(
        &mut self,
        step: u64,
        horizon: u32,
        command: Command,
        agents: &[AgentStateMsg],
    ) -> Result<(), PublishError> {
        crate::check_broadcast_agents(agents)?;
        let mut sample = self
            .state_pub
            .loan_uninit()
            .map_err(|e| PublishError::Loan {
                service: STATE_SERVICE.into(),
                cause: cause(e),
            })?;
        let p = sample.payload_mut().as_mut_ptr();
        // SAFETY: `p` points to a properly aligned, writable SwarmStateMsg-sized
        // buffer we own until `send`; every byte is written below (all fields are
        // plain data for which all-zero is valid) before `assume_init`.
        let sample = unsafe {
            core::ptr::addr_of_mut!((*p).step).write(step);
            core::ptr::addr_of_mut!((*p).n_agents).write(agents.len() as u32);
            core::ptr::addr_of_mut!((*p).horizon).write(horizon);
            core::ptr::addr_of_mut!((*p).command).write(command.as_u32());
            let m = self.obstacles.len();
            core::ptr::addr_of_mut!((*p).n_obstacles).write(m as u32);
            core::ptr::addr_of_mut!((*p).cutoff_ns).write(self.cutoff_ns);
            let dst = core::ptr::addr_of_mut!((*p).agents) as *mut AgentStateMsg;
            core::ptr::copy_nonoverlapping(agents.as_ptr(), dst, agents.len());
            core::ptr::write_bytes(dst.add(agents.len()), 0, MAX_AGENTS - agents.len());
            let dst = core::ptr::addr_of_mut!((*p).obstacles) as *mut ObstacleMsg;
            core::ptr::copy_nonoverlapping(self.obstacles.as_ptr(), dst, m);
            core::ptr::write_bytes(dst.add(m), 0, MAX_OBSTACLES - m);
            sample.assume_init()
        };
        sample.send().map_err(|e| PublishError::Send {
            service: STATE_SERVICE.into(),
            cause: cause(e),
        })?;
        Ok(())
    }

    /// Sets the obstacles every following broadcast carries (the first
    /// [`MAX_OBSTACLES`]).
    pub fn set_obstacles(&mut self, obstacles: &[ObstacleMsg]) {
        self.obstacles.clear();
        self.obstacles
            .extend_from_slice(crate::carried_obstacles(obstacles));
    }

    /// Sets the plan cut-off every following broadcast carries
    /// ([`crate::cutoff`]; 0: none).
    pub fn set_cutoff(&mut self, cutoff_ns: u64) {
        self.cutoff_ns = cutoff_ns;
    }

    /// Agent `agent`'s realtime cut-off verdict for `step` after `op`, on
    /// the run's wake board ([`crate::verdict`]).
    pub fn verdict(
        &self,
        agent: usize,
        step: u64,
        op: crate::verdict::VerdictOp,
    ) -> Option<crate::verdict::Verdict> {
        self.board.verdict(agent, step, op)
    }

    /// Wakes every agent. Returns how many agents have the run open (a
    /// SIGKILLed agent counts until it is restarted).
    pub fn wake_all(&mut self) -> Result<usize, NotifyError> {
        self.board.wake_all_agents().map_err(board_notify_error)?;
        Ok(self.board.present_agents())
    }

    /// Wakes the given agents, all at once: one system call per group of
    /// 32 agents in which one of them sleeps ([`WakeBoard`]). Fails (waking
    /// no one) for an index `>= n`.
    pub fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        crate::check_wake_targets(agents, self.n)?;
        self.board
            .wake_agents(agents.iter().copied())
            .map_err(board_notify_error)?;
        Ok(())
    }

    /// Before broadcasting step `step`: `sinks` agents will report their
    /// plans of it ([`crate::AgentPorts::wake_coordinator_after`]), and only
    /// the last of them wakes the coordinator ([`WakeBoard::expect_sinks`]).
    pub fn expect_sinks(&mut self, step: u64, sinks: usize) {
        self.board
            .expect_sinks(step, sinks.min(u32::MAX as usize) as u32);
    }

    /// Moves the agents that woke the coordinator (ids `< n`) from the
    /// board into `woken`. Returns whether any id was set.
    fn take_board_wakes(&mut self) -> bool {
        let mut words = [0u64; MAX_AGENTS / 64];
        if !self.board.take_coordinator_wakes(&mut words) {
            return false;
        }
        for (w, &bits) in words.iter().enumerate() {
            let mut bits = bits;
            while bits != 0 {
                let id = w * 64 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                self.woken.insert(id);
            }
        }
        true
    }

    /// Blocks until an agent wakes the coordinator or `timeout` passes.
    /// Wake-ups persist until consumed, so "drain, then wait" loses none.
    /// SIGINT/SIGTERM end the wait with [`WaitError::Interrupt`] /
    /// [`WaitError::TerminationRequest`].
    pub fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            check_signal()?;
            // Hand the current broadcast (history) to subscribers that joined
            // late. Rate-limited: it walks all n subscribers, and the
            // coordinator waits several times per step.
            if self.last_refresh.elapsed() >= REFRESH_PERIOD {
                let _ = self.state_pub.update_connections();
                self.last_refresh = Instant::now();
            }
            if self.take_board_wakes() {
                return Ok(Wake::Notified);
            }
            let remaining = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::MAX,
            };
            if remaining.is_zero() {
                return Ok(Wake::TimedOut);
            }
            let end = self
                .board
                .coordinator_sleep(remaining.min(WAIT_SLICE))
                .map_err(board_wait_error)?;
            check_signal()?;
            if end == SliceEnd::Woken && self.take_board_wakes() {
                return Ok(Wake::Notified);
            }
        }
    }

    /// Appends to `out` every agent's current plan that was not handed out
    /// before (copies, in agent order). A blackboard holds only the newest
    /// plan: one an agent overwrote before this call is never seen (only
    /// late plans of past steps can be, which the clock discards anyway).
    /// A hello from a new writer pid marks the agent attached (and counts
    /// in [`Self::hello_count`]); hellos never appear in `out`. A plan from
    /// a pid no hello announced (a restarted agent whose hello was
    /// overwritten before this drain, or bytes written into the board by
    /// another process) is handed out like any other: the caller validates
    /// it and tells a restart from garbage by its validity. Returns how
    /// many plans were appended; reading a blackboard cannot fail, the
    /// `Result` is the transport contract's.
    pub fn drain_plans(&mut self, out: &mut Vec<PlanMsg>) -> Result<usize, ReceiveError> {
        self.woken.clear();
        let all: Vec<usize> = (0..self.plan_boards.len()).collect();
        self.drain_from(&all, out)
    }

    /// Moves the ids of the agents that woke the coordinator since the last
    /// drain or call into `out` (appended, each once) and forgets them.
    pub fn take_woken(&mut self, out: &mut Vec<usize>) {
        self.woken.take_into(out);
    }

    /// Like [`Self::drain_plans`], but only from the given agents (ids out of
    /// range are skipped). With [`Self::take_woken`] this lets the caller
    /// drain the agents that woke it plus everyone it knows they waited for.
    pub fn drain_plans_of(
        &mut self,
        agents: &[usize],
        out: &mut Vec<PlanMsg>,
    ) -> Result<usize, ReceiveError> {
        self.drain_from(agents, out)
    }

    fn drain_from(
        &mut self,
        agents: &[usize],
        out: &mut Vec<PlanMsg>,
    ) -> Result<usize, ReceiveError> {
        let before = out.len();
        out.append(&mut self.pending);
        for &i in agents {
            let Some(board) = self.plan_boards.get_mut(i) else {
                continue;
            };
            let plan = board.slots.current();
            if plan.pid == 0 {
                continue; // nothing written yet
            }
            if plan.is_hello() {
                // A hello with a new pid is a new agent process. Only a
                // hello addressed to this board counts: bytes scribbled
                // into the board's shared memory are no agent's identity.
                if plan.pid != board.pid && plan.agent as usize == i {
                    board.pid = plan.pid;
                    board.taken = None;
                    board.hellos = board.hellos.saturating_add(1);
                }
                continue;
            }
            if plan.is_waiting_marker() {
                // No plan: the agent's plan of that step follows (and must
                // not be taken for one already drained).
                continue;
            }
            if board.taken == Some(plan.step) {
                continue;
            }
            board.taken = Some(plan.step);
            out.push(plan);
        }
        Ok(out.len() - before)
    }

    /// Number of agents whose hello has been seen (by [`Self::drain_plans`]
    /// or [`Self::wait_for_agents`]).
    pub fn attached_agents(&self) -> usize {
        self.plan_boards.iter().filter(|b| b.hellos > 0).count()
    }

    /// Whether agent `i`'s hello has been seen.
    pub fn is_attached(&self, agent: usize) -> bool {
        self.hello_count(agent) > 0
    }

    /// How many hellos agent `i` sent (a restarted agent says hello again).
    pub fn hello_count(&self, agent: usize) -> u32 {
        self.plan_boards.get(agent).map_or(0, |b| b.hellos)
    }

    /// Number of agent processes that currently hold their plan writer
    /// (alive or dead-but-not-cleaned-up), read from the services.
    pub fn connected_publishers(&self) -> usize {
        self._plan_services
            .iter()
            .map(|s| s.dynamic_config().number_of_writers())
            .sum()
    }

    /// Blocks until all `n` agents said hello or `timeout` passes. Plans
    /// (non-hello) that arrive meanwhile are kept for the next
    /// [`Self::drain_plans`].
    pub fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError> {
        let deadline = Instant::now() + timeout;
        let mut buf = Vec::new();
        loop {
            self.drain_plans(&mut buf).map_err(HelloError::Receive)?;
            self.pending.append(&mut buf);
            if self.attached_agents() == self.n {
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                let missing = (0..self.n)
                    .filter(|&i| self.hello_count(i) == 0)
                    .take(8)
                    .collect();
                return Err(HelloError::Timeout {
                    attached: self.attached_agents(),
                    expected: self.n,
                    missing,
                });
            }
            self.wait_woken(deadline - now).map_err(HelloError::Wait)?;
        }
    }
}
