//! An agent's ports.

use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::writer::EntryHandleMutError;
use iceoryx2::prelude::NodeBuilder;
use iceoryx2::sample::Sample;

use crate::common::*;
use crate::error::*;
use crate::msg::*;
use crate::namespace::RunNamespace;
use crate::services::*;
use crate::signal;
use crate::verdict::{Verdict, VerdictOp};
use crate::wake_board::{BoardError, SliceEnd, WakeBoard};

/// A received state broadcast, read in place from shared memory (zero copy;
/// derefs to [`SwarmStateMsg`]). Release it before holding more than two:
/// the service lends each agent at most four samples at a time.
pub struct StateSample(Sample<Svc, SwarmStateMsg, ()>);

impl core::ops::Deref for StateSample {
    type Target = SwarmStateMsg;
    fn deref(&self) -> &SwarmStateMsg {
        self.0.payload()
    }
}

impl core::fmt::Debug for StateSample {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("StateSample")
            .field("step", &self.step)
            .field("n_agents", &self.n_agents)
            .field("command", &self.command)
            .finish_non_exhaustive()
    }
}

/// Everything one agent talks through. Opens (never creates) the services
/// of a run the coordinator created.
///
/// Ports: a `swarm/state` subscriber, the `swarm/plan/{agent}` blackboard
/// writer, the run's [`WakeBoard`] (through which it wakes and is woken),
/// plus lazily created and cached readers of `swarm/plan/{j}` for the
/// neighbours it chooses. Not `Send`: open and use it on one thread.
pub struct AgentPorts {
    agent: usize,
    n: usize,
    node: IpcNode,
    state_sub: Sub<SwarmStateMsg>,
    // Declared before the writer it writes through (fields drop in order).
    plan_entry: PlanEntryMut,
    _plan_writer: BoardWriter,
    /// This process's id, stamped into every plan ([`PlanMsg::pid`]).
    pid: u32,
    board: WakeBoard,
    /// Per agent j: the reader of j's plan blackboard, if any (indexed by
    /// j). Boxed: the agent scans this vector every step.
    plans: Vec<Option<Box<PlanSlots>>>,
}

impl core::fmt::Debug for AgentPorts {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("AgentPorts")
            .field("agent", &self.agent)
            .field("n", &self.n)
            .field("plan_readers", &self.plan_readers())
            .finish_non_exhaustive()
    }
}

impl AgentPorts {
    /// Opens agent `agent`'s ports of the run in `ns` created for `n`
    /// agents, then publishes its hello ([`PlanMsg::hello`]) and wakes the
    /// coordinator. Fails with [`OpenError::ServiceMissing`] when the
    /// coordinator has not created the run (yet): see [`Self::open_timeout`].
    ///
    /// If the agent's plan writer is still held by a
    /// dead process (a SIGKILLed predecessor), the namespace's dead nodes are
    /// cleaned up ([`RunNamespace::cleanup`]) and the open is retried once.
    pub fn open(ns: &RunNamespace, agent: usize, n: usize) -> Result<Self, OpenError> {
        match Self::open_once(ns, agent, n) {
            Err(OpenError::AgentAlreadyAttached { .. }) if ns.cleanup().cleaned > 0 => {
                Self::open_once(ns, agent, n)
            }
            r => r,
        }
    }

    fn open_once(ns: &RunNamespace, agent: usize, n: usize) -> Result<Self, OpenError> {
        if n == 0 || n > MAX_AGENTS || agent >= n {
            return Err(OpenError::InvalidAgent { agent, n });
        }
        let node = NodeBuilder::new()
            .name(&node_name(&format!("swarm-agent-{agent}")))
            .config(ns.config())
            .create::<Svc>()
            .map_err(|e| OpenError::Node { cause: cause(e) })?;

        let state_service = node
            .service_builder(&service_name(STATE_SERVICE))
            .publish_subscribe::<SwarmStateMsg>()
            .open()
            .map_err(|e| open_error(STATE_SERVICE, e))?;
        let state_sub =
            state_service
                .subscriber_builder()
                .create()
                .map_err(|e| OpenError::Port {
                    service: STATE_SERVICE.into(),
                    cause: cause(e),
                })?;

        let plan_name = plan_service(agent);
        let plan = node
            .service_builder(&service_name(&plan_name))
            .blackboard_opener::<u64>()
            .open()
            .map_err(|e| open_error(&plan_name, e))?;
        let plan_writer = plan.writer_builder().create().map_err(|e| match cause(e) {
            c if c == "ExceedsMaxSupportedWriters" => OpenError::AgentAlreadyAttached { agent },
            c => OpenError::Port {
                service: plan_name.clone(),
                cause: c,
            },
        })?;
        // The first slot no (killed) predecessor holds: see `PLAN_SLOTS`.
        let mut plan_entry = None;
        for k in 0..PLAN_SLOTS {
            match plan_writer.entry::<PlanMsg>(&k) {
                Ok(e) => {
                    plan_entry = Some(e);
                    break;
                }
                Err(EntryHandleMutError::HandleAlreadyExists) => {}
                Err(e) => {
                    return Err(OpenError::Port {
                        service: plan_name.clone(),
                        cause: cause(e),
                    })
                }
            }
        }
        let plan_entry = plan_entry.ok_or(OpenError::NoPlanSlot {
            agent,
            slots: PLAN_SLOTS as usize,
        })?;

        let mut board = WakeBoard::open(ns, n).map_err(|e| match e {
            BoardError::Missing => OpenError::ServiceMissing {
                service: WAKE_BOARD.into(),
            },
            e => OpenError::Incompatible {
                service: WAKE_BOARD.into(),
                cause: e.to_string(),
            },
        })?;
        board.attach_agent(agent);
        signal::install_handler();
        let mut ports = AgentPorts {
            agent,
            n,
            node,
            state_sub,
            plan_entry,
            _plan_writer: plan_writer,
            pid: std::process::id(),
            board,
            plans: (0..n).map(|_| None).collect(),
        };
        ports
            .publish_plan(&PlanMsg::hello(agent as u32))
            .map_err(OpenError::Hello)?;
        ports.wake_coordinator().map_err(|e| {
            OpenError::Hello(PublishError::Send {
                service: WAKE_BOARD.into(),
                cause: e.to_string(),
            })
        })?;
        Ok(ports)
    }

    /// [`Self::open`], retrying while the run's services do not exist yet
    /// (the coordinator is still starting), for at most `timeout`.
    pub fn open_timeout(
        ns: &RunNamespace,
        agent: usize,
        n: usize,
        timeout: Duration,
    ) -> Result<Self, OpenError> {
        let deadline = Instant::now() + timeout;
        loop {
            match Self::open(ns, agent, n) {
                Err(OpenError::ServiceMissing { .. }) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(10));
                }
                r => return r,
            }
        }
    }

    /// This agent's index.
    pub fn agent(&self) -> usize {
        self.agent
    }

    /// Number of agents of the run.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The iceoryx2 node (diagnostics).
    pub fn node_name(&self) -> String {
        self.node.name().to_string()
    }

    /// Takes the newest queued state broadcast, if any, without blocking
    /// (older queued ones are skipped and released).
    pub fn try_state(&mut self) -> Result<Option<StateSample>, ReceiveError> {
        let mut newest = None;
        loop {
            match self.state_sub.receive() {
                Ok(Some(s)) => newest = Some(s),
                Ok(None) => return Ok(newest.map(StateSample)),
                Err(e) => {
                    return Err(ReceiveError::Receive {
                        service: STATE_SERVICE.into(),
                        cause: cause(e),
                    })
                }
            }
        }
    }

    /// Waits at most `timeout` for the next state broadcast and returns the
    /// newest one queued (`Ok(None)` on timeout). Consumes pending wake-ups
    /// (also plan wake-ups: callers re-check plans after a wait anyway).
    pub fn wait_state(&mut self, timeout: Duration) -> Result<Option<StateSample>, WaitError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            if let Some(s) = self.try_state().map_err(WaitError::Receive)? {
                return Ok(Some(s));
            }
            let remaining = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::MAX,
            };
            if remaining.is_zero() {
                return Ok(None);
            }
            // A wait may end early (a wake-up for a plan): loop until our
            // own deadline.
            self.wait_woken(remaining)?;
        }
    }

    /// Subscribes to agent `j`'s plans: opens a reader of its blackboard
    /// (idempotent; the port is cached until [`Self::close_plan_reader`]). The
    /// reader sees `j`'s current plan at once, and every later one; only
    /// the newest is kept, which is all an agent uses.
    pub fn open_plan_reader(&mut self, j: usize) -> Result<(), OpenReaderError> {
        if j >= self.n || j == self.agent {
            return Err(OpenReaderError::InvalidAgent { agent: j });
        }
        if self.has_plan_reader(j) {
            return Ok(());
        }
        let name = plan_service(j);
        let port = |e: String| OpenReaderError::Port {
            service: name.clone(),
            cause: e,
        };
        let svc = self
            .node
            .service_builder(&service_name(&name))
            .blackboard_opener::<u64>()
            .open()
            .map_err(|e| OpenReaderError::Service {
                service: name.clone(),
                cause: cause(e),
            })?;
        self.plans[j] = Some(Box::new(PlanSlots::open(&svc).map_err(port)?));
        Ok(())
    }

    /// Drops the reader of agent `j`'s plan board. Returns whether one existed.
    pub fn close_plan_reader(&mut self, j: usize) -> bool {
        self.plans.get_mut(j).and_then(Option::take).is_some()
    }

    /// Whether this agent has a reader of agent `j`'s plan board.
    pub fn has_plan_reader(&self, j: usize) -> bool {
        self.plans.get(j).is_some_and(Option::is_some)
    }

    /// The agents whose plan boards this agent has readers of, ascending.
    pub fn plan_readers(&self) -> Vec<usize> {
        (0..self.plans.len())
            .filter(|&j| self.has_plan_reader(j))
            .collect()
    }

    /// Agent `j`'s current plan (a copy of its blackboard entry), or `None`
    /// when `j` has not planned since its process started (nothing written,
    /// or only its hello). Fails only without a reader of `j`'s board.
    pub fn latest_plan(&mut self, j: usize) -> Result<Option<PlanMsg>, ReceiveError> {
        let link = self
            .plans
            .get_mut(j)
            .and_then(Option::as_mut)
            .ok_or(ReceiveError::NoReader { agent: j })?;
        let p = link.current();
        Ok((p.pid != 0 && !p.is_hello()).then_some(p))
    }

    /// Writes this agent's plan into its `swarm/plan/{agent}` blackboard
    /// entry (one copy into shared memory, no serialisation, the same cost
    /// however many read it), stamped with this process's pid. Wakes no
    /// one: call [`Self::wake_agents`] / [`Self::wake_coordinator`] next.
    /// Cannot fail (the `Result` is the transport contract's).
    pub fn publish_plan(&mut self, plan: &PlanMsg) -> Result<(), PublishError> {
        let mut p = *plan;
        p.pid = self.pid;
        self.plan_entry.update_with_copy(p);
        Ok(())
    }

    /// Wakes each agent of `agents` through the wake board: one system
    /// call per group of 32 agents in which one of them sleeps, none if
    /// none does. Fails for an index `>= n` or this agent's own.
    pub fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        if let Some(&j) = agents.iter().find(|&&j| j >= self.n || j == self.agent) {
            return Err(NotifyError::InvalidAgent { agent: j });
        }
        self.board
            .wake_agents(agents.iter().copied())
            .map_err(board_notify_error)?;
        Ok(())
    }

    /// Agent `agent`'s realtime cut-off verdict for `step` after `op`, on
    /// the run's wake board ([`crate::verdict`]).
    pub fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        self.board.verdict(agent, step, op)
    }

    /// Wakes the coordinator, telling it that this agent did.
    pub fn wake_coordinator(&mut self) -> Result<(), NotifyError> {
        self.board
            .wake_coordinator(self.agent)
            .map_err(board_notify_error)?;
        Ok(())
    }

    /// After publishing the plan of `step` as a sink (no one waits for
    /// this agent): tells the coordinator, and wakes it only if this is the
    /// last sink of the step it waits for ([`WakeBoard::wake_coordinator_after`]).
    pub fn wake_coordinator_after(&mut self, step: u64) -> Result<(), NotifyError> {
        self.board
            .wake_coordinator_after(self.agent, step)
            .map_err(board_notify_error)?;
        Ok(())
    }

    /// Blocks until this agent is woken (by the coordinator or an agent) or
    /// `timeout` passes. Wake-ups persist until consumed, so "check data,
    /// then wait" loses none; a wake-up may be spurious for the caller's
    /// purpose, so re-check. SIGINT/SIGTERM end the wait with
    /// [`WaitError::Interrupt`] / [`WaitError::TerminationRequest`].
    pub fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        let deadline = Instant::now().checked_add(timeout);
        loop {
            check_signal()?;
            let remaining = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::MAX,
            };
            let end = self
                .board
                .agent_wait(self.agent, remaining.min(WAIT_SLICE))
                .map_err(board_wait_error)?;
            check_signal()?;
            if matches!(end, SliceEnd::Woken | SliceEnd::WokenAtTimeout) {
                return Ok(Wake::Notified);
            }
            if remaining.is_zero() || deadline.is_some_and(|d| Instant::now() >= d) {
                return Ok(Wake::TimedOut);
            }
        }
    }
}
