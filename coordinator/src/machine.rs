//! The coordinator as a state machine over any transport
//! ([`swarm_ipc::CoordinatorTransport`]: iceoryx2, Zenoh or in memory).
//!
//! **Lifecycle** (driven by [`crate::run`], or by a unit test):
//!
//! * [`Coordinator::new`] — validates the configuration and sets up the
//!   swarm's true state `x_0`, nothing on the wire yet;
//! * [`Coordinator::start`] — waits for every agent's hello, then opens the
//!   run directory (if any) and, for the realtime clock, the death watch;
//! * [`Coordinator::step`] — one sampling step `k`:
//!   1. **broadcast** the measured `x_k` ([`swarm_sim::Truth::measure`])
//!      with each agent's status, previous plan and the
//!      step's wake schedule (`swarm_control::schedule`), and wake the agents
//!      that wait for no one;
//!   2. **record** step `k - 1` while the agents plan;
//!   3. **collect** plans until the clock says so: lockstep, every active
//!      agent's plan, or `agent_timeout` without one; realtime, the step's
//!      deadline `t0 + (k + 1) T`. Every plan is validated
//!      ([`swarm_ipc::validate::check_plan`]): a forged or malformed one is
//!      counted under `rejected_messages` and never applied;
//!   4. **apply** each first mode with eq. 8 and the disturbance (the same
//!      [`swarm_sim::Truth::advance`] as `swarm sim`), with the rules below
//!      for the agents without a plan;
//! * [`Coordinator::stop`] — records the last step, broadcasts stop and
//!   writes the run directory (or abandons it after a failure).
//!
//! **Rules for an agent without a plan by the deadline.** Its previous
//! plan's next mode is applied (its plan shifted by one, `HOLD` appended).
//! Realtime: that is a deadline miss (`deadline_misses`, and a row of
//! `misses.csv`); `max_misses` in a row declare it failed. Realtime, a plan
//! that does not count under the step's plan cut-off (stamped after it and
//! not released by a waiting marker: [`swarm_ipc::cutoff`]) is such a
//! miss too, so the coordinator applies what the members waiting for it
//! assumed. Lockstep: after `agent_timeout`, the missing
//! agents whose own dependencies all delivered are the cause and are
//! declared failed (the others were blocked on them). An agent whose
//! process is known dead (the transport's liveness, at the liveness checks
//! of a long collect, or the death watch beside the realtime clock) is
//! failed at once with `process died`. A failed agent holds still
//! (`HOLD`) and stays in everyone's clusters as an obstacle; when it
//! delivers a valid plan for the current step again it **rejoins** (the
//! plan is applied). A new hello from an agent is a restarted process.
//! Every one of these events is a fault in `summary.json`.

use std::path::Path;
use std::time::{Duration, Instant};

use swarm_config::{Clock, Config, Strategy};
use swarm_control::{Controller, Delivered, Network, Schedule, StepView};
use swarm_ipc::cutoff;
use swarm_ipc::validate::check_plan;
use swarm_ipc::verdict::{Verdict, VerdictOp};
use swarm_ipc::{
    AgentStateMsg, Command, CoordinatorTransport, PlanMsg, AGENT_ACTIVE, AGENT_FAILED, FLAG_SPIN,
    FLAG_WAKE_COORDINATOR, MAX_HORIZON,
};
use swarm_model::{Mode, ModelParams, State};
use swarm_output::{Fault, MissPhase, MissRow, Summary};
use swarm_sim::{initial_states, Recorder, Truth};

use crate::death_watch::DeathWatch;
use crate::{failed, ClockTimes, CoordinatorError};

/// First liveness check of a step (normal steps finish well before this).
pub const LIVENESS_FIRST: Duration = Duration::from_millis(30);
/// Liveness checks while a step waits.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// Lockstep: how long a step waits, beyond its active agents, for a failed
/// agent it probes (a healthy agent answers in well under a millisecond).
pub const PROBE_WAIT: Duration = Duration::from_millis(20);
/// Lockstep: a failed agent is probed at the next step, then after 2, 4,
/// ... steps without an answer, at most this many apart (a hung agent
/// costs [`PROBE_WAIT`] per probe: ~1 s over a 100 s run).
pub const MAX_PROBE_GAP: u64 = 256;

/// The key under which a rejected plan is counted in `rejected_messages`:
/// its agent's (`agent3`) when the id is one of the run's, else `unknown`
/// (bytes written into a plan board by another process carry any id: they
/// must not mint a key each).
pub fn rejected_key(agent: u32, n: usize) -> String {
    if (agent as usize) < n {
        format!("agent{agent}")
    } else {
        "unknown".into()
    }
}

/// The clock's rules that are not in the configuration.
#[derive(Debug, Clone)]
pub struct Rules {
    /// Lockstep: time without a plan before the missing agents that are
    /// the cause are declared failed.
    pub agent_timeout: Duration,
    /// Realtime: consecutive deadline misses that declare an agent failed.
    pub max_misses: u32,
    /// `--agent-scheduling fifo`: set every agent's real-time priority by
    /// its height in the step's dependency graph.
    pub fifo: bool,
    /// The run id (the fifo rule acts only on this run's agent processes).
    pub run_id: String,
}

impl Default for Rules {
    fn default() -> Self {
        Rules {
            agent_timeout: Duration::from_secs(5),
            max_misses: 3,
            fifo: false,
            run_id: String::new(),
        }
    }
}

/// What one step did (for tests and tools; the recorder has the rest).
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The step index k.
    pub step: u64,
    /// The mode applied to each agent (eq. 8).
    pub applied: Vec<Mode>,
    /// The agents without a valid plan by the deadline (failed ones aside).
    pub missed: Vec<usize>,
    /// Each agent's failed flag after the step.
    pub failed: Vec<bool>,
}

/// Logs and records that agent `d`'s process died at step `k`.
fn record_death(rec: &mut Recorder, d: usize, k: u64) {
    tracing::error!(agent = d, step = k, "agent failed: its process died");
    rec.add_fault(Fault {
        agent: d,
        step: k,
        cause: "process died".into(),
    });
}

/// The broadcast entries of the swarm: states, previous plans, status.
pub fn state_msgs(states: &[State], previous: &[Vec<Mode>], failed: &[bool]) -> Vec<AgentStateMsg> {
    states
        .iter()
        .enumerate()
        .map(|(i, x)| {
            let mut m = AgentStateMsg::ZERO;
            m.state = *x;
            for (t, mode) in previous[i].iter().enumerate().take(MAX_HORIZON) {
                m.last_modes[t] = mode.index();
            }
            m.status = if failed[i] {
                AGENT_FAILED
            } else {
                AGENT_ACTIVE
            };
            m
        })
        .collect()
}

/// Moves the coordinator's thread to `SCHED_FIFO` at `priority` (it is
/// under `SCHED_FIFO` already, so this cannot need more permission than it
/// had); a failure only costs speed and is logged.
fn coordinator_priority(priority: i32) {
    if let Err(e) = swarm_sched::set_own_fifo_priority(priority) {
        tracing::warn!("cannot move the coordinator to SCHED_FIFO priority {priority}: {e}");
    }
}

/// A finished step's record (metrics, trajectory), written while the
/// agents plan the next one instead of on the critical path.
type Unrecorded = (u64, Vec<Mode>, Vec<f64>);

/// The coordinator of one run over transport `T` (see the module doc).
pub struct Coordinator<T: CoordinatorTransport> {
    t: T,
    cfg: Config,
    rules: Rules,
    n: usize,
    horizon: usize,
    clock: Clock,
    model: ModelParams,
    ctl: Controller,
    /// Cores for the schedule's spin-wait decision ([`CoordinatorTransport::spin_cores`]).
    cores: usize,
    /// Cores of this machine (the `solve_per_core` diagnostic).
    machine_cores: usize,
    /// The true states.
    states: Vec<State>,
    /// The measured states of the current step (what is broadcast and
    /// planned from: the truth plus measurement noise, [`Truth::measure`]).
    measured: Vec<State>,
    /// The truth integration shared with `swarm sim` ([`Truth::advance`]).
    truth: Truth,
    previous: Vec<Vec<Mode>>,
    /// The imperfect network's delivered plans (None: perfect network) and
    /// the previous plans broadcast from them (`swarm_control::network`).
    delivered: Option<Delivered>,
    net_previous: Vec<Vec<Mode>>,
    /// The obstacles of the current step, as broadcast.
    obstacles: Vec<swarm_control::ObstacleState>,
    obstacle_msgs: Vec<swarm_ipc::ObstacleMsg>,
    is_failed: Vec<bool>,
    misses: Vec<u32>,
    /// Agents whose death was recorded (until they plan again).
    reported_dead: Vec<bool>,
    /// Each agent's process, from its plans (`PlanMsg::pid`; 0: none yet).
    agent_pid: Vec<u32>,
    hellos: Vec<u32>,
    /// Lockstep: the next step at which a failed agent is probed, and the
    /// gap after that (see [`PROBE_WAIT`]).
    probe_at: Vec<u64>,
    probe_gap: Vec<u64>,
    /// Agents whose degraded plans (`PlanMsg::unread` > 0) were logged, once each.
    degraded_seen: Vec<bool>,
    priorities: swarm_sched::Priorities,
    rec: Option<Recorder>,
    watch: Option<DeathWatch>,
    clock_times: ClockTimes,
    period: Duration,
    t0: Instant,
    unrecorded: Option<Unrecorded>,
    /// When the previous step's last plan was in (see [`ClockTimes`]).
    collected: Option<Instant>,
    buf: Vec<PlanMsg>,
    /// Realtime: the current step's start `due_k` and plan cut-off
    /// (`swarm_ipc::cutoff`), and when its broadcast went out, on the
    /// CLOCK_MONOTONIC clock in ns (all 0: none, lockstep and step 0).
    due_ns: u64,
    cutoff_ns: u64,
    broadcast_ns: u64,
    k: u64,
}

impl<T: CoordinatorTransport> Coordinator<T> {
    /// A coordinator for `cfg` over `t` (validated; the swarm at `x_0`).
    pub fn new(cfg: &Config, rules: Rules, t: T) -> Result<Self, CoordinatorError> {
        swarm_sim::validate(cfg).map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
        if cfg.strategy == Strategy::Csmpc {
            return Err(CoordinatorError::Invalid(
                "strategy csmpc is centralised: run it with `swarm sim`".into(),
            ));
        }
        let n = cfg.agents;
        if t.n() != n {
            return Err(CoordinatorError::Invalid(format!(
                "the transport is for {} agents, the configuration for {n}",
                t.n()
            )));
        }
        let horizon = if cfg.strategy == Strategy::Dclf {
            1
        } else {
            cfg.horizon
        };
        let cores = t.spin_cores();
        Ok(Coordinator {
            cfg: cfg.clone(),
            n,
            horizon,
            clock: cfg.clock,
            model: swarm_control::model_params(cfg),
            ctl: Controller::new(cfg),
            cores,
            machine_cores: std::thread::available_parallelism().map_or(1, |c| c.get()),
            states: initial_states(cfg),
            measured: Vec::with_capacity(n),
            truth: Truth::new(cfg),
            previous: vec![Vec::new(); n],
            delivered: Network::new(cfg).map(|net| Delivered::new(net, n, horizon)),
            net_previous: vec![Vec::new(); n],
            obstacles: Vec::new(),
            obstacle_msgs: Vec::new(),
            is_failed: vec![false; n],
            misses: vec![0; n],
            reported_dead: vec![false; n],
            agent_pid: vec![0; n],
            hellos: vec![0; n],
            probe_at: vec![0; n],
            probe_gap: vec![1; n],
            degraded_seen: vec![false; n],
            priorities: swarm_sched::Priorities::new(n),
            rec: None,
            watch: None,
            clock_times: ClockTimes::default(),
            period: Duration::from_secs_f64(cfg.dt),
            t0: Instant::now(),
            unrecorded: None,
            collected: None,
            buf: Vec::new(),
            due_ns: 0,
            cutoff_ns: 0,
            broadcast_ns: 0,
            k: 0,
            rules,
            t,
        })
    }

    /// Waits at most `hello_timeout` for every agent's hello, then opens the
    /// run directory `out` (None: record in memory only) and, on the
    /// realtime clock, the death watch.
    pub fn start(
        &mut self,
        hello_timeout: Duration,
        out: Option<&Path>,
    ) -> Result<(), CoordinatorError> {
        self.t.wait_for_agents(hello_timeout).map_err(|e| match e {
            swarm_ipc::HelloError::Wait(w) if w.is_termination() => CoordinatorError::Terminated,
            e => failed(e),
        })?;
        tracing::info!(n = self.n, "all agents attached");
        self.hellos = (0..self.n).map(|i| self.t.hello_count(i)).collect();
        if self.clock == Clock::Realtime {
            self.watch = Some(DeathWatch::start(self.t.death_probe()).map_err(failed)?);
        }
        let rec =
            Recorder::new(&self.cfg, self.clock.as_str(), &self.states, out).map_err(failed)?;
        self.rec = Some(rec);
        self.t0 = Instant::now();
        Ok(())
    }

    /// Whether every step of the run is done.
    pub fn is_done(&self) -> bool {
        self.k >= self.cfg.steps()
    }

    /// The next step's index.
    pub fn next_step(&self) -> u64 {
        self.k
    }

    /// The swarm's true state now.
    pub fn states(&self) -> &[State] {
        &self.states
    }

    /// Each agent's failed flag now.
    pub fn failed_agents(&self) -> &[bool] {
        &self.is_failed
    }

    /// The transport (tests look at what was sent).
    pub fn transport(&self) -> &T {
        &self.t
    }

    /// What the record says so far (`summary.json` as it would be now).
    pub fn summary_so_far(&self) -> Option<Summary> {
        self.rec.as_ref().map(|r| r.summary(0.0))
    }

    /// Runs every remaining step.
    pub fn run_to_end(&mut self) -> Result<(), CoordinatorError> {
        while !self.is_done() {
            self.step()?;
        }
        Ok(())
    }

    /// One sampling step (see the module doc). Call [`Self::start`] first.
    pub fn step(&mut self) -> Result<StepReport, CoordinatorError> {
        let k = self.k;
        let n = self.n;
        if self.rec.is_none() {
            return Err(CoordinatorError::Failed(
                "step before start: no agent has attached".into(),
            ));
        }
        // A termination request must end the run even when no wait is
        // pending (e.g. every agent failed and the clock only sleeps).
        if swarm_ipc::signal::termination_requested().is_some() {
            return Err(CoordinatorError::Terminated);
        }
        let span = tracing::debug_span!("step", step = k);
        let _g = span.enter();
        self.reanchor(k);
        self.set_cutoff(k);
        self.truth.measure(&self.states, k, &mut self.measured);
        if let Some(d) = &self.delivered {
            d.previous_all(k, &mut self.net_previous);
        }
        if !self.cfg.obstacles.is_empty() {
            swarm_sim::obstacles_at(&self.cfg, k, &mut self.obstacles);
            self.obstacle_msgs.clear();
            self.obstacle_msgs
                .extend(self.obstacles.iter().map(|o| swarm_ipc::ObstacleMsg {
                    centre: o.centre,
                    velocity: o.velocity,
                    radius: o.radius,
                    _pad: 0,
                }));
            self.t.set_obstacles(&self.obstacle_msgs);
        }
        let (schedule, t_sched) = self.schedule(k);
        let woken = self.broadcast(k, &schedule, t_sched)?;
        // `states` still holds the previous step's result here.
        if let Some((kp, applied_p, times_p)) = self.unrecorded.take() {
            let rec = self.rec.as_mut().ok_or_else(|| failed("no recorder"))?;
            rec.record_step(kp, &applied_p, &times_p, None, &self.states)
                .map_err(failed)?;
        }
        let collected = self.collect(k, &schedule, woken)?;
        let report = self.apply(k, &schedule, collected)?;
        self.k += 1;
        debug_assert_eq!(report.applied.len(), n);
        Ok(report)
    }

    /// The previous plans the broadcast carries: the applied ones, or under
    /// an imperfect network the newest delivered ones.
    fn broadcast_previous(&self) -> &[Vec<Mode>] {
        if self.delivered.is_some() {
            &self.net_previous
        } else {
            &self.previous
        }
    }

    fn recorder(&mut self) -> Result<&mut Recorder, CoordinatorError> {
        self.rec
            .as_mut()
            .ok_or_else(|| CoordinatorError::Failed("no recorder".into()))
    }

    /// Realtime: a clock that fell behind (the machine stalled, a step
    /// overran) re-anchors so this step still gets a full period, instead
    /// of racing through deadlines already past, where every agent would
    /// miss and, three steps on, be declared failed.
    fn reanchor(&mut self, k: u64) {
        if self.clock == Clock::Realtime && k > 0 {
            let due = self.t0 + self.period * k as u32;
            let now = Instant::now();
            if now > due + self.period {
                tracing::warn!(
                    step = k,
                    behind_ms = (now - due).as_secs_f64() * 1e3,
                    "realtime clock fell behind; re-anchored"
                );
                self.t0 = now - self.period * k as u32;
            }
        }
    }

    /// Realtime, step k > 0: the plan cut-off `due_k + CUTOFF_FRACTION T`
    /// the broadcast carries (`swarm_ipc::cutoff`); none otherwise (step 0
    /// is waited for like a lockstep one).
    fn set_cutoff(&mut self, k: u64) {
        (self.due_ns, self.cutoff_ns) = if self.clock == Clock::Realtime && k > 0 {
            let due = self.t0 + self.period * k as u32;
            (cutoff::instant_ns(due), cutoff::cutoff_of(due, self.period))
        } else {
            (0, 0)
        };
        self.t.set_cutoff(self.cutoff_ns);
    }

    /// `at` (CLOCK_MONOTONIC ns) in ms after the step's start `due_ns`
    /// (None without a start, or for an unstamped time).
    fn ms_after_due(due_ns: u64, at: u64) -> Option<f64> {
        (due_ns != 0 && at != 0).then_some((at as f64 - due_ns as f64) * 1e-6)
    }

    /// What was late in a miss (see [`MissPhase`]): the broadcast, if it
    /// went out with less than half the agents' window to the cut-off
    /// left; else, for a plan that came, whether the agent received the
    /// broadcast only at or after the cut-off.
    fn miss_phase(
        window_ms: f64,
        broadcast_late_ms: Option<f64>,
        came: bool,
        woken_late_ms: Option<f64>,
    ) -> MissPhase {
        if broadcast_late_ms.is_some_and(|b| b >= 0.5 * window_ms) {
            MissPhase::BroadcastLate
        } else if !came {
            MissPhase::NeverCame
        } else if woken_late_ms.is_some_and(|w| w >= window_ms) {
            MissPhase::NotWoken
        } else {
            MissPhase::SolvedLate
        }
    }

    /// The agents' window before the cut-off, in ms.
    fn window_ms(&self) -> f64 {
        self.period.as_secs_f64() * cutoff::CUTOFF_FRACTION * 1e3
    }

    /// Realtime: a plan of an earlier step drained now completes that
    /// step's miss record (its lateness and phase); it is never applied.
    fn late_plan_of_earlier_step(&mut self, p: &PlanMsg) -> Result<(), CoordinatorError> {
        let i = p.agent as usize;
        // Only the known process's plans (a forged one must not write the record).
        if self.clock != Clock::Realtime
            || p.published_ns == 0
            || self
                .agent_pid
                .get(i)
                .is_none_or(|&pid| pid == 0 || pid != p.pid)
        {
            return Ok(());
        }
        let window_ms = self.window_ms();
        let due_of = |s: u64| {
            // The step's start on today's anchor (a re-anchor since moves it).
            cutoff::instant_ns(self.t0 + self.period * s as u32)
        };
        let due = due_of(p.step);
        let rec = self.recorder()?;
        if let Some(row) = rec.miss_mut(p.step, i) {
            if row.late_ms.is_none() {
                row.late_ms = Self::ms_after_due(due, p.published_ns);
                row.woken_late_ms = Self::ms_after_due(due, p.woken_ns);
                row.phase =
                    Self::miss_phase(window_ms, row.broadcast_late_ms, true, row.woken_late_ms);
            }
        }
        Ok(())
    }

    /// The step's wake schedule (see `swarm_control::schedule`): the agents
    /// wake each other along the dependency graph and only the sinks wake
    /// the coordinator, so the coordinator is off the chain.
    fn schedule(&mut self, k: u64) -> (Schedule, Instant) {
        let t_sched = Instant::now();
        let ranks_k = self.ctl.ranks(&self.measured);
        let schedule = Schedule::new(
            &self.ctl,
            &StepView {
                step: k,
                states: &self.measured,
                ranks: &ranks_k,
                failed: &self.is_failed,
                previous: self.broadcast_previous(),
            },
            self.cores,
        );
        if self.rules.fifo {
            let run_id = &self.rules.run_id;
            let agent_pid = &self.agent_pid;
            let u = self.priorities.update(
                &schedule.height,
                |i| agent_pid[i],
                |i, pid| swarm_sched::is_agent_process(pid, run_id, i),
                &mut swarm_sched::Kernel,
            );
            self.clock_times.priority_changes += u.changed as u64;
        }
        tracing::debug!(
            levels = schedule.levels,
            serial = schedule.serial.iter().filter(|&&x| x).count(),
            "dependency levels"
        );
        (schedule, t_sched)
    }

    /// Publishes `x_k` with the schedule and wakes the first level; returns
    /// when the first wake-up went out.
    fn broadcast(
        &mut self,
        k: u64,
        schedule: &Schedule,
        t_sched: Instant,
    ) -> Result<Instant, CoordinatorError> {
        let n = self.n;
        let mut msgs = state_msgs(&self.measured, self.broadcast_previous(), &self.is_failed);
        for (i, m) in msgs.iter_mut().enumerate() {
            for &j in &schedule.wakes[i] {
                m.add_wake(j);
            }
            if schedule.wakes_coordinator[i] {
                m.flags |= FLAG_WAKE_COORDINATOR;
            }
            if schedule.serial[i] {
                m.flags |= FLAG_SPIN;
            }
        }
        let t_pub = Instant::now();
        // Only the last sink to finish wakes the coordinator.
        self.t.expect_sinks(
            k,
            (0..n)
                .filter(|&i| schedule.wakes_coordinator[i] && !self.is_failed[i])
                .count(),
        );
        self.t
            .expect_plans(k, self.is_failed.iter().filter(|f| !**f).count());
        self.broadcast_ns = if self.cutoff_ns != 0 {
            cutoff::monotonic_ns()
        } else {
            0
        };
        self.t
            .publish_state(k, self.horizon as u32, Command::Plan, &msgs)
            .map_err(failed)?;
        let t_wake = Instant::now();
        // (Under fifo the kernel wakes the sleepers of one futex call
        // highest priority first: its waiter queues are priority-sorted.)
        let mut first = schedule.first_level(&self.is_failed);
        self.clock_times.first_wakes += first.len() as u64;
        // Failed agents may be alive (slow, or restarted): wake them too, so
        // they can plan this step and rejoin.
        first.extend((0..n).filter(|&i| self.is_failed[i]));
        // All at once: one system call per 32 agents (the wake board).
        self.t.wake_agents(&first).map_err(failed)?;
        let woken = Instant::now();
        if let Some(t) = self.collected.take() {
            self.clock_times.serial += woken - t;
            self.clock_times.apply += t_sched - t;
            self.clock_times.schedule += t_pub - t_sched;
            self.clock_times.broadcast += t_wake - t_pub;
            self.clock_times.wake += woken - t_wake;
        }
        Ok(woken)
    }

    /// Whether a valid plan of step `k` counts (realtime: `swarm_ipc::verdict`
    /// on one host, committing it if its agent has not; the stamps of
    /// `swarm_ipc::cutoff::plan_counts` without verdict words).
    fn counts(&self, p: &PlanMsg, k: u64) -> bool {
        if self.cutoff_ns == 0 {
            return true;
        }
        match self.t.verdict(p.agent as usize, k, VerdictOp::Commit) {
            Some(v) => v == Verdict::Counts,
            None => cutoff::plan_counts(p, self.cutoff_ns, self.period),
        }
    }

    /// At the cut-off of step `k`, on a transport with verdict words:
    /// every agent not committed is held if a member it waits for
    /// (`deps`) has not committed either, else cut (`swarm_ipc::verdict`).
    fn seal(&mut self, k: u64, deps: &[Vec<usize>]) {
        let t = &self.t;
        if t.verdict(0, k, VerdictOp::Read).is_none() {
            return; // no verdict words: the stamps and markers decide
        }
        let committed: Vec<bool> = (0..self.n)
            .map(|i| t.verdict(i, k, VerdictOp::Read) == Some(Verdict::Counts))
            .collect();
        let mut out = Vec::new();
        swarm_ipc::verdict::seal(&committed, deps, |i, op| t.verdict(i, k, op), &mut out);
        let cut = out.iter().filter(|v| **v == Verdict::Cut).count();
        if cut > 0 {
            tracing::debug!(step = k, cut, "agents cut at the cut-off");
        }
    }

    /// Collects the plans of step `k` until the clock says so.
    fn collect(
        &mut self,
        k: u64,
        schedule: &Schedule,
        woken: Instant,
    ) -> Result<Collected, CoordinatorError> {
        let n = self.n;
        let clock = self.clock;
        // Step 0 is always waited for (agents set up their subscriptions
        // then); the realtime clock starts when it is done.
        let step_clock = if k == 0 { Clock::Lockstep } else { clock };
        let deadline = match step_clock {
            Clock::Lockstep => Instant::now() + self.rules.agent_timeout,
            Clock::Realtime => self.t0 + self.period * (k as u32 + 1),
        };
        // Lockstep under fifo: collect at the agents' lowest priority, so
        // a sink waking the coordinator does not preempt an agent (it
        // drains when a core is free); back on top for the serial part.
        // Realtime keeps the top priority: its deadline must be kept.
        let low_collect = self.rules.fifo && step_clock == Clock::Lockstep;
        if low_collect {
            coordinator_priority(swarm_sched::AGENT_PRIORITY_MIN);
        }
        let mut plans: Vec<Option<PlanMsg>> = vec![None; n];
        // Realtime: valid plans of this step stamped at or after its
        // cut-off (`swarm_ipc::cutoff`): misses, never applied.
        let mut late: Vec<Option<PlanMsg>> = vec![None; n];
        let mut modes_of: Vec<Vec<Mode>> = vec![Vec::new(); n];
        let mut pending = self.is_failed.iter().filter(|f| !**f).count();
        let mut next_liveness = Instant::now() + LIVENESS_FIRST;
        let mut death = false;
        let mut full_drain = false;
        // Agents whose plan queue was drained this step after they or a
        // member waiting for them woke the coordinator.
        let mut drained = vec![false; n];
        let mut visit: Vec<usize> = Vec::new();
        let mut drain_list: Vec<usize> = Vec::new();
        let mut buf = std::mem::take(&mut self.buf);
        // Realtime with failed agents: keep draining until the deadline,
        // so an agent that plans again rejoins even if it is the only one.
        let rejoin_window = clock == Clock::Realtime && k > 0 && self.is_failed.iter().any(|&f| f);
        // Lockstep: failed agents due for a probe are waited for a little
        // beyond the active ones (they plan from the broadcast like
        // everyone, it woke them), so one that answers again rejoins;
        // without it a lockstep run whose agents had all failed (e.g. while
        // their plan boards were scribbled over) never waited again.
        let probing: Vec<bool> = (0..n)
            .map(|i| clock == Clock::Lockstep && self.is_failed[i] && k >= self.probe_at[i])
            .collect();
        let mut probing_left = probing.iter().filter(|&&p| p).count();
        let probe_deadline = Instant::now() + PROBE_WAIT;
        // Realtime: the step's cut-off, when the agents still without a
        // plan are woken (`swarm_ipc::cutoff`).
        let mut cutoff_wake = (self.cutoff_ns != 0 && step_clock == Clock::Realtime).then(|| {
            self.t0 + self.period * k as u32 + self.period.mul_f64(cutoff::CUTOFF_FRACTION)
        });
        let probe_open = |left: usize| left > 0 && Instant::now() < probe_deadline;
        // A probed agent may plan without waking anyone (a failed agent is
        // no sink the coordinator waits for): its board is drained in full,
        // first at once, and once more when the probe's wait ran out.
        if probing_left > 0 {
            full_drain = true;
        }
        while pending > 0
            || (rejoin_window && Instant::now() < deadline)
            || probe_open(probing_left)
            || (probing_left > 0 && full_drain)
        {
            buf.clear();
            let drained_all = full_drain;
            if full_drain {
                self.t.drain_plans(&mut buf).map_err(failed)?;
                full_drain = false;
            } else {
                // A sink that woke us has published, so has everyone it
                // waited for, transitively: drain them all, each once.
                visit.clear();
                self.t.take_woken(&mut visit);
                drain_list.clear();
                while let Some(i) = visit.pop() {
                    if i < n && !drained[i] {
                        drained[i] = true;
                        drain_list.push(i);
                        visit.extend_from_slice(&schedule.deps[i]);
                    }
                }
                self.t
                    .drain_plans_of(&drain_list, &mut buf)
                    .map_err(failed)?;
            }
            for p in buf.drain(..) {
                if p.is_waiting_marker() {
                    continue; // no plan (realtime: the agent's plan follows)
                }
                if p.step < k && (p.agent as usize) < n {
                    // A late plan of an earlier step (realtime): recorded, not applied.
                    self.late_plan_of_earlier_step(&p)?;
                    continue;
                }
                let i = (p.agent as usize).min(n - 1);
                match check_plan(
                    &p,
                    p.agent as usize,
                    k,
                    self.horizon,
                    &self.measured[i],
                    &self.model,
                ) {
                    Ok(modes) => {
                        if plans[i].is_none() && late[i].is_none() && !self.counts(&p, k) {
                            // Stamped too late: the members waiting for it
                            // planned without it, so it is a miss.
                            tracing::debug!(
                                agent = i,
                                step = k,
                                late_ms = Self::ms_after_due(self.due_ns, p.published_ns),
                                "plan stamped after the cut-off"
                            );
                            if !self.is_failed[i] {
                                pending -= 1;
                            }
                            late[i] = Some(p);
                        } else if plans[i].is_none() && late[i].is_none() {
                            if self.is_failed[i] {
                                // A slow or restarted agent, not a dead one: it plans again, so it rejoins.
                                self.is_failed[i] = false;
                                self.reported_dead[i] = false;
                                self.misses[i] = 0;
                                if probing[i] {
                                    probing_left -= 1;
                                }
                                tracing::warn!(
                                    agent = i,
                                    step = k,
                                    "agent rejoined: planning again"
                                );
                                self.recorder()?.add_fault(Fault {
                                    agent: i,
                                    step: k,
                                    cause: "rejoined: planning again".into(),
                                });
                            } else {
                                pending -= 1;
                            }
                            plans[i] = Some(p);
                            modes_of[i] = modes;
                        }
                    }
                    Err(why) => {
                        tracing::warn!(agent = p.agent, step = k, "plan rejected: {why}");
                        self.recorder()?.add_rejected(&rejected_key(p.agent, n));
                    }
                }
            }
            // Who woke us before publishing (or is named by a bogus
            // wake-up) must be drainable again when its plan does come.
            for &i in &drain_list {
                if plans[i].is_none() {
                    drained[i] = false;
                }
            }
            drain_list.clear();
            if pending == 0 && !rejoin_window && !probe_open(probing_left) {
                break;
            }
            let now = Instant::now();
            if now >= deadline {
                if !drained_all {
                    // Every plan that came before the step closes counts,
                    // also those of agents no wake-up named (the agents
                    // waiting for them planned with them).
                    full_drain = true;
                    continue;
                }
                break;
            }
            if now >= next_liveness || self.t.deaths_noticed() {
                next_liveness = now + LIVENESS_PERIOD;
                full_drain = true;
                // Safety net for a slow step: wake everyone (spurious wake-ups are harmless).
                self.t.wake_all().map_err(failed)?;
                for d in self.t.dead_agents() {
                    if d < n && !self.is_failed[d] && plans[d].is_none() {
                        self.is_failed[d] = true;
                        pending -= 1;
                        death = true;
                        let rec = self.recorder()?;
                        record_death(rec, d, k);
                    }
                }
                if death {
                    // Agents blocked on the dead one cannot finish this step: move on.
                    self.t.clean_dead();
                    break;
                }
                continue;
            }
            let mut until = deadline.min(next_liveness);
            // At the cut-off, wake every agent without a plan: one waiting
            // for a late member sleeps until that member wakes it (the wake
            // schedule), so without this it would not even take the
            // broadcast in time to stand in for the late one.
            if let Some(at) = cutoff_wake {
                if now >= at {
                    cutoff_wake = None;
                    let unplanned: Vec<usize> = (0..n)
                        .filter(|&i| plans[i].is_none() && late[i].is_none())
                        .collect();
                    // On one host the verdicts are fixed now, before the
                    // agents look (`swarm_ipc::verdict`).
                    self.seal(k, &schedule.deps);
                    self.t.wake_agents(&unplanned).map_err(failed)?;
                    continue;
                }
                until = until.min(at);
            }
            if pending == 0 && !rejoin_window {
                until = until.min(probe_deadline);
            }
            self.clock_times.waits += 1;
            match self
                .t
                .wait_woken(until.saturating_duration_since(Instant::now()))
            {
                Ok(swarm_ipc::Wake::TimedOut) => full_drain = true,
                Ok(_) => {}
                Err(e) if e.is_termination() => return Err(CoordinatorError::Terminated),
                Err(e) => return Err(failed(e)),
            }
        }
        self.buf = buf;
        let mut dropped = Vec::new();
        self.t.take_rejected(&mut dropped);
        if !dropped.is_empty() {
            tracing::warn!(
                step = k,
                count = dropped.len(),
                "messages dropped by the transport (e.g. failed authentication)"
            );
        }
        for source in dropped {
            self.recorder()?.add_rejected(&source);
        }
        if low_collect {
            coordinator_priority(swarm_sched::COORDINATOR_PRIORITY);
        }
        // Probed and silent: probe again later (doubling the gap); active
        // again: probed at once should it fail again.
        for (i, &probed) in probing.iter().enumerate().take(n) {
            if !self.is_failed[i] {
                self.probe_gap[i] = 1;
                self.probe_at[i] = 0;
            } else if probed {
                self.probe_at[i] = k + self.probe_gap[i];
                self.probe_gap[i] = (self.probe_gap[i] * 2).min(MAX_PROBE_GAP);
            }
        }
        let now = Instant::now();
        self.clock_times.collect += now - woken;
        Ok(Collected {
            plans,
            late,
            modes_of,
            death,
            at: now,
        })
    }

    /// Applies the step's modes (eq. 8) with the rules for missing plans.
    fn apply(
        &mut self,
        k: u64,
        schedule: &Schedule,
        c: Collected,
    ) -> Result<StepReport, CoordinatorError> {
        let n = self.n;
        let clock = self.clock;
        let Collected {
            plans,
            late,
            mut modes_of,
            death,
            at,
        } = c;
        // A valid plan from a new pid is a restarted agent whose hello was
        // overwritten before it was drained (the hello count below covers
        // the others); bytes scribbled into a board never pass validation,
        // so they change no agent's identity.
        let mut new_process = vec![false; n];
        for (i, (pid, p)) in self.agent_pid.iter_mut().zip(&plans).enumerate() {
            if let Some(p) = p {
                new_process[i] = *pid != 0 && *pid != p.pid;
                *pid = p.pid;
                if p.unread > 0 {
                    let rec = self.rec.as_mut().ok_or_else(|| failed("no recorder"))?;
                    rec.add_degraded(1);
                    if !self.degraded_seen[i] {
                        self.degraded_seen[i] = true;
                        tracing::warn!(
                            agent = i,
                            step = k,
                            unread = p.unread,
                            "agent planned without the plans of members it cannot read \
                             (no reader left for it: another process holds them?); they were held still"
                        );
                    }
                }
            }
        }
        if tracing::enabled!(tracing::Level::INFO) {
            let solve = |i: usize| plans[i].as_ref().map_or(0.0, |p| p.solve_time_s);
            self.clock_times.solve_critical_path += schedule.critical_path(&self.is_failed, solve);
            self.clock_times.solve_per_core +=
                (0..n).map(solve).sum::<f64>() / self.machine_cores as f64;
        }
        self.clock_times.steps += 1;
        self.collected = Some(at);
        // Realtime: an agent failed for missed deadlines may have died;
        // the node scan that tells runs beside the clock (see
        // `death_watch`) and its answer is used at the deadline it is
        // ready by.
        if let Some(watch) = self.watch.as_mut() {
            let dead = watch.poll().unwrap_or_default();
            for d in dead {
                if d >= n || self.reported_dead[d] || plans[d].is_some() {
                    continue;
                }
                self.reported_dead[d] = true;
                self.is_failed[d] = true;
                let rec = self.rec.as_mut().ok_or_else(|| failed("no recorder"))?;
                record_death(rec, d, k);
            }
        }
        // A new process for an agent (its hello count went up): it was restarted.
        for i in 0..n {
            let now = self.t.hello_count(i);
            if now > self.hellos[i] || new_process[i] {
                self.hellos[i] = now;
                if plans[i].is_none() {
                    // Its next plan's pid is the new process's: not a second restart.
                    self.agent_pid[i] = 0;
                }
                tracing::warn!(
                    agent = i,
                    step = k,
                    "agent restarted: a new process said hello"
                );
                self.recorder()?.add_fault(Fault {
                    agent: i,
                    step: k,
                    cause: "restarted: a new process said hello".into(),
                });
            }
        }
        // Who is still missing, and which of them are the cause (not blocked on someone else).
        let missing: Vec<usize> = (0..n)
            .filter(|&i| !self.is_failed[i] && plans[i].is_none())
            .collect();
        let mut root_cause = vec![false; n];
        if clock == Clock::Lockstep && !death && !missing.is_empty() {
            for &i in &missing {
                root_cause[i] = schedule.deps[i].iter().all(|&j| plans[j].is_some());
            }
        }
        let mut applied = vec![Mode::HOLD; n];
        let mut times = vec![f64::NAN; n];
        let mut missed = 0;
        for i in 0..n {
            if self.is_failed[i] {
                self.previous[i] = Vec::new();
                continue;
            }
            match &plans[i] {
                Some(p) => {
                    applied[i] = modes_of[i][0];
                    if let Some(d) = self.delivered.as_mut() {
                        d.record(i, k, &modes_of[i]);
                    }
                    times[i] = p.solve_time_s;
                    if p.status != 0 {
                        self.recorder()?.add_infeasible(1);
                    }
                    self.previous[i] = std::mem::take(&mut modes_of[i]);
                    self.misses[i] = 0;
                }
                None => {
                    missed += 1;
                    self.misses[i] += 1;
                    tracing::debug!(
                        agent = i,
                        step = k,
                        late = late[i].is_some(),
                        "no plan by the deadline"
                    );
                    if clock == Clock::Realtime {
                        let broadcast_late_ms = Self::ms_after_due(self.due_ns, self.broadcast_ns);
                        let (late_ms, woken_late_ms) = match &late[i] {
                            Some(p) => (
                                Self::ms_after_due(self.due_ns, p.published_ns),
                                Self::ms_after_due(self.due_ns, p.woken_ns),
                            ),
                            None => (None, None),
                        };
                        let phase = Self::miss_phase(
                            self.window_ms(),
                            broadcast_late_ms,
                            late[i].is_some(),
                            woken_late_ms,
                        );
                        self.recorder()?.add_miss(MissRow {
                            step: k,
                            agent: i,
                            phase,
                            late_ms,
                            woken_late_ms,
                            broadcast_late_ms,
                        });
                    }
                    applied[i] = self.previous[i].get(1).copied().unwrap_or(Mode::HOLD);
                    let mut shifted: Vec<Mode> = self.previous[i].iter().skip(1).copied().collect();
                    if !shifted.is_empty() {
                        shifted.push(Mode::HOLD);
                    }
                    self.previous[i] = shifted;
                    let fail = match clock {
                        Clock::Lockstep => root_cause[i],
                        Clock::Realtime => self.misses[i] >= self.rules.max_misses,
                    };
                    if fail {
                        self.is_failed[i] = true;
                        self.previous[i] = Vec::new();
                        applied[i] = Mode::HOLD;
                        let cause = match clock {
                            Clock::Lockstep => {
                                format!(
                                    "no plan within {} s",
                                    self.rules.agent_timeout.as_secs_f64()
                                )
                            }
                            Clock::Realtime => {
                                format!("{} consecutive deadline misses", self.misses[i])
                            }
                        };
                        tracing::error!(agent = i, step = k, "agent failed: {cause}");
                        self.recorder()?.add_fault(Fault {
                            agent: i,
                            step: k,
                            cause,
                        });
                        // Was it a death? (Asked beside the clock.)
                        if let Some(watch) = self.watch.as_mut() {
                            watch.request();
                        }
                    } else if clock == Clock::Lockstep {
                        tracing::warn!(agent = i, step = k, "no plan (blocked on a failed member): previous plan's next mode applied");
                    }
                }
            }
        }
        if clock == Clock::Realtime {
            self.recorder()?.add_deadline_misses(missed);
            // The step's critical path: its last counted plan's stamp.
            let last = plans
                .iter()
                .flatten()
                .filter_map(|p| Self::ms_after_due(self.due_ns, p.published_ns))
                .max_by(f64::total_cmp);
            if let Some(ms) = last {
                self.recorder()?.add_step_path(ms * 1e-3);
            }
        }
        self.truth.advance(&mut self.states, &applied, k);
        let report = StepReport {
            step: k,
            applied: applied.clone(),
            missed: missing,
            failed: self.is_failed.clone(),
        };
        self.unrecorded = Some((k, applied, times));
        if k == 0 {
            // The realtime clock starts now: step 1 is due one period from here.
            self.t0 = Instant::now() - self.period;
        }
        if clock == Clock::Realtime {
            let next = self.t0 + self.period * (k as u32 + 1);
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
        Ok(report)
    }

    /// Ends the run: records the last step (after `outcome` Ok), broadcasts
    /// stop, and writes the run directory, or abandons it (after an error,
    /// which is returned). The wall time is counted from `started`.
    pub fn stop(
        mut self,
        outcome: Result<(), CoordinatorError>,
        started: Instant,
    ) -> Result<Summary, CoordinatorError> {
        let mut outcome = outcome;
        if outcome.is_ok() {
            if let Some((kp, applied_p, times_p)) = self.unrecorded.take() {
                if let Some(rec) = self.rec.as_mut() {
                    if let Err(e) = rec.record_step(kp, &applied_p, &times_p, None, &self.states) {
                        outcome = Err(failed(e));
                    }
                }
            }
        }
        if self.rules.fifo {
            // The stop must not wait behind the agents (a collect may have ended early).
            coordinator_priority(swarm_sched::COORDINATOR_PRIORITY);
        }
        let _ = self.t.publish_state(
            self.cfg.steps(),
            self.horizon as u32,
            Command::Stop,
            &state_msgs(&self.states, &self.previous, &self.is_failed),
        );
        let _ = self.t.wake_all();
        self.clock_times.log();
        let rec = self.rec.take();
        if let Err(e) = outcome {
            if let Some(rec) = rec {
                rec.abandon();
            }
            return Err(e);
        }
        let rec = rec.ok_or_else(|| failed("the run never started"))?;
        rec.finish(started.elapsed().as_secs_f64(), &self.states)
            .map_err(failed)
    }
}

/// What the collect phase of a step gathered.
struct Collected {
    plans: Vec<Option<PlanMsg>>,
    /// Valid plans stamped after the cut-off (realtime): misses.
    late: Vec<Option<PlanMsg>>,
    modes_of: Vec<Vec<Mode>>,
    /// A death was found while collecting (the step moved on).
    death: bool,
    /// When collecting ended.
    at: Instant,
}
