//! The in-memory transport: the coordinator's and the agents' state
//! machines driven inside one process, without shared memory or a network.
//!
//! A [`MemoryBus`] is one run: the newest state broadcast, each agent's
//! newest plan (a blackboard, as `swarm/plan/{i}` is over iceoryx2), the
//! pending wake-ups and which agents are dead. [`MemoryBus::coordinator`]
//! and [`MemoryBus::agent`] hand out the two sides of
//! [`crate::CoordinatorTransport`] / [`crate::AgentTransport`]; each side
//! may live on its own thread (a whole swarm on threads), or a test plays
//! the agents itself: [`MemoryCoordinator::on_publish`] runs a closure each
//! time a broadcast goes out, which writes the agents' plans
//! ([`MemoryBus::write_plan`]), holds one back until the coordinator next
//! waits ([`MemoryBus::hold_plan`], a plan that arrives while it collects),
//! forges one, or stays silent, and [`MemoryBus::kill`] marks an agent's
//! "process" dead. That is how the deadline, failure, rejoin and rogue-plan
//! rules of the coordinator are unit-tested without processes.
//!
//! Semantics are those of the iceoryx2 ports, except that the coordinator
//! is handed every write once (not every step's plan once), as over Zenoh,
//! where a forged plan may come before the honest one of the same step: a
//! plan read is a copy of the newest one; a hello from a new writer pid,
//! addressed to the board, is a restart (a plan with a new pid is not:
//! the coordinator tells a restart from garbage by the plan's validity);
//! wake-ups persist until consumed; [`MemoryBus::refuse_readers`] makes
//! subscriptions to an agent's plans fail, as iceoryx2 does once another
//! process took every reader slot of its board.

use core::time::Duration;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Instant;

use crate::error::*;
use crate::msg::*;
use crate::transport::{
    carried_obstacles, check_broadcast_agents, check_wake_targets, AgentTransport,
    CoordinatorTransport, DeathProbe,
};
use crate::verdict::{Verdict, VerdictOp};
use crate::{Wake, WokenSet};
use core::sync::atomic::AtomicU64;

/// What a run on the bus holds.
#[derive(Debug)]
struct Bus {
    n: usize,
    /// The newest broadcast and its sequence number (0: none yet).
    broadcast: Option<Arc<SwarmStateMsg>>,
    broadcast_seq: u64,
    /// Per agent: the newest plan (pid 0: nothing written) and how many
    /// were written.
    plans: Vec<PlanMsg>,
    written: Vec<u64>,
    /// Plans held back until the coordinator's next wait.
    held: Vec<PlanMsg>,
    /// The coordinator's view per agent: writer pid seen, hellos, writes
    /// handed out.
    seen_pid: Vec<u32>,
    hellos: Vec<u32>,
    taken: Vec<u64>,
    /// Who woke the coordinator (each once) and whether a wake-up is pending.
    woken: WokenSet,
    coordinator_pending: bool,
    agent_pending: Vec<bool>,
    dead: Vec<bool>,
    /// Subscriptions to these agents' plans are refused.
    refused: Vec<bool>,
    deaths_noticed: bool,
    coordinator_alive: bool,
    /// (step, pause) of [`MemoryBus::stall_coordinator`].
    coordinator_stall: Option<(u64, Duration)>,
    /// Per agent: (step, pause) of [`MemoryBus::stall_at_broadcast`].
    stalls: Vec<Option<(u64, Duration)>>,
    /// Per agent: the pause of [`MemoryBus::slow_after_cut_off`], and the
    /// last step it was paused in.
    slow: Vec<Option<(Duration, u64)>>,
}

#[derive(Debug)]
struct Shared {
    bus: Mutex<Bus>,
    coordinator: Condvar,
    agents: Condvar,
    /// The realtime cut-off's verdict words ([`crate::verdict`]), if this
    /// bus has them ([`MemoryBus::with_verdicts`]).
    verdicts: Option<Vec<AtomicU64>>,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, Bus> {
        // A panicking test thread must not wedge the others: the data is
        // plain values, consistent after every statement.
        self.bus.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// One in-memory run of `n` agents (cheap to clone: a handle).
#[derive(Debug, Clone)]
pub struct MemoryBus {
    shared: Arc<Shared>,
}

/// The process id an in-memory agent stamps into its plans: `1000 + agent`
/// (see [`MemoryBus::agent_with_pid`] for a "restarted" one).
pub const fn memory_pid(agent: usize) -> u32 {
    1000 + agent as u32
}

impl MemoryBus {
    /// A bus for `n` agents (1 ..= [`MAX_AGENTS`]; larger is clamped),
    /// without verdict words: the realtime cut-off is decided by the plans'
    /// stamps and waiting markers, as over Zenoh ([`crate::cutoff`]).
    pub fn new(n: usize) -> MemoryBus {
        Self::build(n, false)
    }

    /// A bus for `n` agents with verdict words, as on the iceoryx2 wake
    /// board: the realtime cut-off is decided by them ([`crate::verdict`]).
    pub fn with_verdicts(n: usize) -> MemoryBus {
        Self::build(n, true)
    }

    fn build(n: usize, verdicts: bool) -> MemoryBus {
        let n = n.clamp(1, MAX_AGENTS);
        MemoryBus {
            shared: Arc::new(Shared {
                bus: Mutex::new(Bus {
                    n,
                    broadcast: None,
                    broadcast_seq: 0,
                    plans: vec![PlanMsg::ZERO; n],
                    written: vec![0; n],
                    held: Vec::new(),
                    seen_pid: vec![0; n],
                    hellos: vec![0; n],
                    taken: vec![0; n],
                    woken: WokenSet::new(n),
                    coordinator_pending: false,
                    agent_pending: vec![false; n],
                    dead: vec![false; n],
                    refused: vec![false; n],
                    deaths_noticed: false,
                    coordinator_alive: true,
                    coordinator_stall: None,
                    stalls: vec![None; n],
                    slow: vec![None; n],
                }),
                coordinator: Condvar::new(),
                agents: Condvar::new(),
                verdicts: verdicts.then(|| (0..n).map(|_| AtomicU64::new(0)).collect()),
            }),
        }
    }

    /// Agent `agent`'s verdict for `step` after `op` (a test playing the
    /// agents does what they would); `None` without verdict words or for
    /// an agent `>= n`.
    pub fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        let w = self.shared.verdicts.as_ref()?.get(agent)?;
        Some(crate::verdict::apply(w, step, op))
    }

    /// Agent `agent` is descheduled for `pause` when the broadcast of
    /// `step` reaches it (its transport hands the broadcast out that much
    /// later), as a process the kernel did not run.
    pub fn stall_at_broadcast(&self, agent: usize, step: u64, pause: Duration) {
        if let Some(s) = self.shared.lock().stalls.get_mut(agent) {
            *s = Some((step, pause));
        }
    }

    /// In every realtime step, agent `agent`'s first return from a wait for
    /// a wake-up at or after the broadcast's cut-off comes `pause` late: the
    /// agent is woken at the cut-off (with every other agent waiting) and
    /// the kernel runs it only then, as on a busy machine.
    pub fn slow_after_cut_off(&self, agent: usize, pause: Duration) {
        if let Some(s) = self.shared.lock().slow.get_mut(agent) {
            *s = Some((pause, 0));
        }
    }

    /// Number of agents.
    pub fn n(&self) -> usize {
        self.shared.lock().n
    }

    /// The coordinator's side.
    pub fn coordinator(&self) -> MemoryCoordinator {
        MemoryCoordinator {
            bus: self.clone(),
            on_publish: None,
            pending: Vec::new(),
            obstacles: Vec::new(),
            cutoff_ns: 0,
        }
    }

    /// Agent `agent`'s side, which says hello at once (pid [`memory_pid`]).
    pub fn agent(&self, agent: usize) -> Result<MemoryAgent, OpenError> {
        self.agent_with_pid(agent, memory_pid(agent))
    }

    /// Agent `agent`'s side as a process with id `pid` (another pid than
    /// before is a restarted agent).
    pub fn agent_with_pid(&self, agent: usize, pid: u32) -> Result<MemoryAgent, OpenError> {
        let n = self.n();
        if agent >= n {
            return Err(OpenError::InvalidAgent { agent, n });
        }
        self.say_hello(agent, pid);
        Ok(MemoryAgent {
            bus: self.clone(),
            agent,
            n,
            pid,
            seen_seq: 0,
            subscribed: vec![false; n],
        })
    }

    /// Writes agent `agent`'s hello as process `pid` and wakes the
    /// coordinator (what opening an agent's ports does).
    pub fn say_hello(&self, agent: usize, pid: u32) {
        let mut hello = PlanMsg::hello(agent as u32);
        hello.pid = pid;
        self.write_plan(hello);
        let mut b = self.shared.lock();
        if agent < b.n {
            b.dead[agent] = false;
        }
        drop(b);
        self.wake_coordinator(agent);
    }

    /// Writes `plan` as agent `plan.agent`'s newest plan (a forged one
    /// too: whatever `agent`, `step` or `pid` it carries; an agent index
    /// out of range is written to the last agent's slot) and wakes the
    /// coordinator as that agent.
    pub fn write_plan(&self, plan: PlanMsg) {
        self.write_plan_quietly(plan);
        self.wake_coordinator(plan.agent as usize);
    }

    /// Writes `plan` without waking the coordinator: a member's plan, which
    /// the coordinator drains when a sink waiting for it wakes it, or in a
    /// full drain.
    pub fn write_plan_quietly(&self, plan: PlanMsg) {
        let mut b = self.shared.lock();
        let i = (plan.agent as usize).min(b.n - 1);
        b.plans[i] = plan;
        b.written[i] += 1;
        drop(b);
        self.shared.agents.notify_all();
    }

    /// The coordinator is descheduled for `pause` in its first wait while
    /// it collects step `step`: the wait returns only then (woken, if a
    /// wake-up is pending by then).
    pub fn stall_coordinator(&self, step: u64, pause: Duration) {
        self.shared.lock().coordinator_stall = Some((step, pause));
    }

    /// Writes `plan` only when the coordinator next waits (a plan that
    /// arrives while it collects, after what was written before).
    pub fn hold_plan(&self, plan: PlanMsg) {
        self.shared.lock().held.push(plan);
    }

    /// Agent `agent` wakes the coordinator: its bit in the coordinator's
    /// woke-me set, and a pending wake-up.
    fn wake_coordinator(&self, agent: usize) {
        let mut b = self.shared.lock();
        let i = agent.min(b.n - 1);
        b.woken.insert(i);
        b.coordinator_pending = true;
        drop(b);
        self.shared.coordinator.notify_all();
    }

    /// Marks agent `agent`'s process dead (what a SIGKILL is to iceoryx2's
    /// node scan or to Zenoh's liveliness).
    pub fn kill(&self, agent: usize) {
        let mut b = self.shared.lock();
        if agent < b.n {
            b.dead[agent] = true;
            b.deaths_noticed = true;
            b.coordinator_pending = true;
        }
        drop(b);
        self.shared.coordinator.notify_all();
    }

    /// Marks the coordinator gone (its agents see
    /// [`AgentTransport::coordinator_alive`] false).
    pub fn kill_coordinator(&self) {
        self.shared.lock().coordinator_alive = false;
        self.shared.agents.notify_all();
    }

    /// From now on every new subscription to agent `agent`'s plans is
    /// refused (as iceoryx2 refuses a reader once every slot of the board
    /// is taken, e.g. by an observer); existing ones stay.
    pub fn refuse_readers(&self, agent: usize) {
        let mut b = self.shared.lock();
        if agent < b.n {
            b.refused[agent] = true;
        }
    }

    /// The newest broadcast, if any.
    pub fn last_broadcast(&self) -> Option<Arc<SwarmStateMsg>> {
        self.shared.lock().broadcast.clone()
    }
}

/// Waits on `cv` until `ready` or `timeout`; returns whether ready.
fn wait_until<'a>(
    cv: &Condvar,
    mut guard: MutexGuard<'a, Bus>,
    timeout: Duration,
    mut ready: impl FnMut(&mut Bus) -> bool,
) -> (MutexGuard<'a, Bus>, bool) {
    let deadline = Instant::now().checked_add(timeout);
    loop {
        if ready(&mut guard) {
            return (guard, true);
        }
        let left = match deadline {
            Some(d) => d.saturating_duration_since(Instant::now()),
            None => Duration::from_secs(3600),
        };
        if left.is_zero() {
            return (guard, false);
        }
        guard = cv
            .wait_timeout(guard, left)
            .map(|(g, _)| g)
            .unwrap_or_else(|e| e.into_inner().0);
    }
}

/// The closure [`MemoryCoordinator::on_publish`] runs for each broadcast.
pub type OnPublish = Box<dyn FnMut(&SwarmStateMsg, &MemoryBus) + Send>;

/// The coordinator's side of a [`MemoryBus`].
pub struct MemoryCoordinator {
    bus: MemoryBus,
    on_publish: Option<OnPublish>,
    /// Plans drained while waiting for the hellos, for the next drain.
    pending: Vec<PlanMsg>,
    /// The obstacles every broadcast carries.
    obstacles: Vec<ObstacleMsg>,
    /// The plan cut-off every broadcast carries.
    cutoff_ns: u64,
}

impl core::fmt::Debug for MemoryCoordinator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MemoryCoordinator")
            .field("bus", &self.bus)
            .finish_non_exhaustive()
    }
}

impl MemoryCoordinator {
    /// Runs `f` after each broadcast is out (with the broadcast and the
    /// bus): a test that plays the agents answers there.
    pub fn on_publish(
        mut self,
        f: impl FnMut(&SwarmStateMsg, &MemoryBus) + Send + 'static,
    ) -> Self {
        self.on_publish = Some(Box::new(f));
        self
    }

    /// The bus.
    pub fn bus(&self) -> &MemoryBus {
        &self.bus
    }

    fn drain_from(&mut self, agents: Option<&[usize]>, out: &mut Vec<PlanMsg>) -> usize {
        let before = out.len();
        out.append(&mut self.pending);
        let mut b = self.bus.shared.lock();
        let all: Vec<usize> = (0..b.n).collect();
        for &i in agents.unwrap_or(&all) {
            if i >= b.n {
                continue;
            }
            let plan = b.plans[i];
            if plan.pid == 0 {
                continue;
            }
            if plan.is_hello() {
                if plan.pid != b.seen_pid[i] && plan.agent as usize == i {
                    b.seen_pid[i] = plan.pid;
                    b.hellos[i] = b.hellos[i].saturating_add(1);
                }
                continue;
            }
            if plan.is_waiting_marker() {
                continue; // no plan: the agent's plan follows
            }
            if b.taken[i] == b.written[i] {
                continue;
            }
            b.taken[i] = b.written[i];
            out.push(plan);
        }
        out.len() - before
    }
}

impl CoordinatorTransport for MemoryCoordinator {
    fn n(&self) -> usize {
        self.bus.n()
    }

    fn set_obstacles(&mut self, obstacles: &[ObstacleMsg]) {
        self.obstacles.clear();
        self.obstacles
            .extend_from_slice(carried_obstacles(obstacles));
    }

    fn set_cutoff(&mut self, cutoff_ns: u64) {
        self.cutoff_ns = cutoff_ns;
    }

    fn publish_state(
        &mut self,
        step: u64,
        horizon: u32,
        command: Command,
        agents: &[AgentStateMsg],
    ) -> Result<(), PublishError> {
        check_broadcast_agents(agents)?;
        let mut msg = Box::new(SwarmStateMsg::ZERO);
        msg.step = step;
        msg.n_agents = agents.len() as u32;
        msg.horizon = horizon;
        msg.command = command.as_u32();
        msg.cutoff_ns = self.cutoff_ns;
        msg.agents[..agents.len()].copy_from_slice(agents);
        msg.n_obstacles = self.obstacles.len() as u32;
        msg.obstacles[..self.obstacles.len()].copy_from_slice(&self.obstacles);
        let msg: Arc<SwarmStateMsg> = Arc::from(msg);
        {
            let mut b = self.bus.shared.lock();
            b.broadcast = Some(msg.clone());
            b.broadcast_seq += 1;
        }
        self.bus.shared.agents.notify_all();
        if let Some(f) = self.on_publish.as_mut() {
            f(&msg, &self.bus);
        }
        Ok(())
    }

    fn wake_all(&mut self) -> Result<usize, NotifyError> {
        let mut b = self.bus.shared.lock();
        b.agent_pending.iter_mut().for_each(|p| *p = true);
        let alive = b.dead.iter().filter(|d| !**d).count();
        drop(b);
        self.bus.shared.agents.notify_all();
        Ok(alive)
    }

    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        let mut b = self.bus.shared.lock();
        check_wake_targets(agents, b.n)?;
        for &a in agents {
            b.agent_pending[a] = true;
        }
        drop(b);
        self.bus.shared.agents.notify_all();
        Ok(())
    }

    fn expect_sinks(&mut self, _step: u64, _sinks: usize) {}

    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        let shared = self.bus.shared.clone();
        let mut b = shared.lock();
        // Held plans arrive now, while the coordinator collects.
        let held = std::mem::take(&mut b.held);
        for p in held {
            let i = (p.agent as usize).min(b.n - 1);
            b.plans[i] = p;
            b.written[i] += 1;
            b.woken.insert(i);
            b.coordinator_pending = true;
        }
        let step = b.broadcast.as_ref().map(|m| m.step);
        if let Some((k, pause)) = b.coordinator_stall {
            if step == Some(k) {
                b.coordinator_stall = None;
                drop(b);
                std::thread::sleep(pause);
                b = shared.lock();
            }
        }
        let (mut b, ready) = wait_until(&shared.coordinator, b, timeout, |b| b.coordinator_pending);
        if ready {
            b.coordinator_pending = false;
            Ok(Wake::Notified)
        } else {
            Ok(Wake::TimedOut)
        }
    }

    fn drain_plans(&mut self, out: &mut Vec<PlanMsg>) -> Result<usize, ReceiveError> {
        {
            let mut b = self.bus.shared.lock();
            b.woken.clear();
        }
        Ok(self.drain_from(None, out))
    }

    fn take_woken(&mut self, out: &mut Vec<usize>) {
        self.bus.shared.lock().woken.take_into(out);
    }

    fn drain_plans_of(
        &mut self,
        agents: &[usize],
        out: &mut Vec<PlanMsg>,
    ) -> Result<usize, ReceiveError> {
        Ok(self.drain_from(Some(agents), out))
    }

    fn attached_agents(&self) -> usize {
        self.bus
            .shared
            .lock()
            .hellos
            .iter()
            .filter(|&&h| h > 0)
            .count()
    }

    fn hello_count(&self, agent: usize) -> u32 {
        self.bus
            .shared
            .lock()
            .hellos
            .get(agent)
            .copied()
            .unwrap_or(0)
    }

    fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError> {
        let deadline = Instant::now() + timeout;
        let mut buf = Vec::new();
        loop {
            // Counts the hellos; plans meanwhile are kept for the next drain.
            self.drain_plans(&mut buf).map_err(HelloError::Receive)?;
            self.pending.append(&mut buf);
            let n = self.n();
            if self.attached_agents() == n {
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                let b = self.bus.shared.lock();
                return Err(HelloError::Timeout {
                    attached: b.hellos.iter().filter(|&&h| h > 0).count(),
                    expected: n,
                    missing: (0..n).filter(|&i| b.hellos[i] == 0).take(8).collect(),
                });
            }
            self.wait_woken(deadline - now).map_err(HelloError::Wait)?;
        }
    }

    fn dead_agents(&mut self) -> Vec<usize> {
        let b = self.bus.shared.lock();
        (0..b.n).filter(|&i| b.dead[i]).collect()
    }

    fn death_probe(&self) -> DeathProbe {
        let shared = self.bus.shared.clone();
        Box::new(move || {
            let b = shared.lock();
            (0..b.n).filter(|&i| b.dead[i]).collect()
        })
    }

    fn deaths_noticed(&mut self) -> bool {
        std::mem::take(&mut self.bus.shared.lock().deaths_noticed)
    }
    fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        self.bus.verdict(agent, step, op)
    }
}

/// An agent's side of a [`MemoryBus`].
#[derive(Debug)]
pub struct MemoryAgent {
    bus: MemoryBus,
    agent: usize,
    n: usize,
    pid: u32,
    seen_seq: u64,
    subscribed: Vec<bool>,
}

impl AgentTransport for MemoryAgent {
    type State = Arc<SwarmStateMsg>;

    fn agent(&self) -> usize {
        self.agent
    }

    fn n(&self) -> usize {
        self.n
    }

    fn wait_state(&mut self, timeout: Duration) -> Result<Option<Self::State>, WaitError> {
        let shared = self.bus.shared.clone();
        let seen = self.seen_seq;
        let b = shared.lock();
        let (b, ready) = wait_until(&shared.agents, b, timeout, |b| {
            b.broadcast_seq > seen || !b.coordinator_alive
        });
        if ready && b.broadcast_seq > seen {
            self.seen_seq = b.broadcast_seq;
            let out = b.broadcast.clone();
            let stall = match (&out, b.stalls[self.agent]) {
                (Some(m), Some((k, pause))) if m.step == k => Some(pause),
                _ => None,
            };
            drop(b);
            if let Some(pause) = stall {
                std::thread::sleep(pause);
            }
            return Ok(out);
        }
        Ok(None)
    }

    fn try_state(&mut self) -> Result<Option<Self::State>, ReceiveError> {
        let b = self.bus.shared.lock();
        if b.broadcast_seq > self.seen_seq {
            self.seen_seq = b.broadcast_seq;
            return Ok(b.broadcast.clone());
        }
        Ok(None)
    }

    fn open_plan_reader(&mut self, j: usize) -> Result<(), OpenReaderError> {
        if j >= self.n || j == self.agent {
            return Err(OpenReaderError::InvalidAgent { agent: j });
        }
        if self.subscribed[j] {
            return Ok(());
        }
        if self.bus.shared.lock().refused[j] {
            return Err(OpenReaderError::Port {
                service: crate::plan_service(j),
                cause: "ExceedsMaxSupportedReaders (in memory: refuse_readers)".into(),
            });
        }
        self.subscribed[j] = true;
        Ok(())
    }

    fn close_plan_reader(&mut self, j: usize) -> bool {
        self.subscribed
            .get_mut(j)
            .map(std::mem::take)
            .unwrap_or(false)
    }

    fn has_plan_reader(&self, j: usize) -> bool {
        self.subscribed.get(j).copied().unwrap_or(false)
    }

    fn latest_plan(&mut self, j: usize) -> Result<Option<PlanMsg>, ReceiveError> {
        if !self.has_plan_reader(j) {
            return Err(ReceiveError::NoReader { agent: j });
        }
        let p = self.bus.shared.lock().plans[j];
        Ok((p.pid != 0 && !p.is_hello()).then_some(p))
    }

    fn publish_plan(&mut self, plan: &PlanMsg) -> Result<(), PublishError> {
        let mut p = *plan;
        p.pid = self.pid;
        let mut b = self.bus.shared.lock();
        b.plans[self.agent] = p;
        b.written[self.agent] += 1;
        Ok(())
    }

    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        let mut b = self.bus.shared.lock();
        if let Some(&j) = agents.iter().find(|&&j| j >= self.n || j == self.agent) {
            return Err(NotifyError::InvalidAgent { agent: j });
        }
        for &j in agents {
            b.agent_pending[j] = true;
        }
        drop(b);
        self.bus.shared.agents.notify_all();
        Ok(())
    }

    fn wake_coordinator(&mut self) -> Result<(), NotifyError> {
        self.bus.wake_coordinator(self.agent);
        Ok(())
    }

    fn wake_coordinator_after(&mut self, _step: u64) -> Result<(), NotifyError> {
        self.bus.wake_coordinator(self.agent);
        Ok(())
    }

    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        let shared = self.bus.shared.clone();
        let me = self.agent;
        let b = shared.lock();
        let (mut b, ready) = wait_until(&shared.agents, b, timeout, |b| b.agent_pending[me]);
        if ready {
            b.agent_pending[me] = false;
        }
        let pause = match (&b.broadcast, b.slow[me]) {
            (Some(m), Some((pause, last)))
                if m.cutoff_ns != 0
                    && last != m.step
                    && crate::cutoff::monotonic_ns() >= m.cutoff_ns =>
            {
                b.slow[me] = Some((pause, m.step));
                Some(pause)
            }
            _ => None,
        };
        drop(b);
        if let Some(pause) = pause {
            std::thread::sleep(pause);
        }
        Ok(if ready {
            Wake::Notified
        } else {
            Wake::TimedOut
        })
    }

    fn coordinator_alive(&mut self) -> bool {
        self.bus.shared.lock().coordinator_alive
    }
    fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        self.bus.verdict(agent, step, op)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_reach_the_coordinator_once_and_a_new_pid_is_a_hello() {
        let bus = MemoryBus::new(2);
        let mut c = bus.coordinator();
        let mut a0 = bus.agent(0).unwrap();
        let _a1 = bus.agent(1).unwrap();
        c.wait_for_agents(Duration::from_secs(1)).unwrap();
        assert_eq!(c.attached_agents(), 2);
        let mut p = PlanMsg::ZERO;
        p.step = 3;
        a0.publish_plan(&p).unwrap();
        a0.wake_coordinator().unwrap();
        assert_eq!(c.wait_woken(Duration::ZERO).unwrap(), Wake::Notified);
        let mut woken = Vec::new();
        c.take_woken(&mut woken);
        assert_eq!(woken, vec![0]);
        let mut out = Vec::new();
        assert_eq!(c.drain_plans_of(&woken, &mut out).unwrap(), 1);
        assert_eq!(out[0].pid, memory_pid(0));
        assert_eq!(c.drain_plans(&mut out).unwrap(), 0, "handed out twice");
        // A restarted agent 0.
        let _again = bus.agent_with_pid(0, 77).unwrap();
        c.drain_plans(&mut out).unwrap();
        assert_eq!(c.hello_count(0), 2);
        assert_eq!(c.hello_count(1), 1);
    }

    #[test]
    fn held_plans_arrive_at_the_next_wait_and_deaths_are_noticed() {
        let bus = MemoryBus::new(3);
        let mut c = bus.coordinator();
        let mut p = PlanMsg::ZERO;
        p.agent = 2;
        p.pid = 9;
        bus.hold_plan(p);
        let mut out = Vec::new();
        c.drain_plans(&mut out).unwrap();
        assert!(out.is_empty());
        assert_eq!(c.wait_woken(Duration::ZERO).unwrap(), Wake::Notified);
        c.drain_plans(&mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert!(!c.deaths_noticed());
        bus.kill(1);
        assert!(c.deaths_noticed());
        assert_eq!(c.dead_agents(), vec![1]);
        assert_eq!((c.death_probe())(), vec![1]);
    }

    #[test]
    fn agents_see_the_newest_broadcast_and_their_wake_ups() {
        let bus = MemoryBus::new(2);
        let mut c = bus.coordinator();
        let mut a = bus.agent(1).unwrap();
        assert!(a.try_state().unwrap().is_none());
        c.publish_state(4, 3, Command::Plan, &[AgentStateMsg::ZERO; 2])
            .unwrap();
        let s = a.wait_state(Duration::from_secs(1)).unwrap().unwrap();
        assert_eq!((s.step, s.n_agents), (4, 2));
        assert!(a.try_state().unwrap().is_none(), "the same broadcast twice");
        assert_eq!(a.wait_woken(Duration::ZERO).unwrap(), Wake::TimedOut);
        c.wake_agents(&[1]).unwrap();
        assert_eq!(a.wait_woken(Duration::ZERO).unwrap(), Wake::Notified);
        assert!(a.latest_plan(0).is_err(), "no reader");
        a.open_plan_reader(0).unwrap();
        assert_eq!(a.latest_plan(0).unwrap(), None);
        assert!(a.coordinator_alive());
        bus.kill_coordinator();
        assert!(!a.coordinator_alive());
    }
}
