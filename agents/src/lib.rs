//! `swarm-agent`: one UAV as its own OS process (SPEC §5).
//!
//! The agent is a state machine over its transport ([`Agent`], generic over
//! [`swarm_ipc::AgentTransport`]: iceoryx2 shared memory on one host, Zenoh
//! across hosts, or in memory in tests), with a documented lifecycle:
//! **new** (open the run's transport, which says hello), **start**
//! (scheduling policy), **step** for every state broadcast of step k: form
//! the cluster (eq. 12) from the measured state, **wait** for the plans of
//! the members that solve earlier (realtime: until the step's plan cut-off,
//! then with a late member on its previous plan shifted, as the coordinator
//! applies it: `swarm_ipc::cutoff`), **solve** the local problem of eq. 16
//! with the same code as `swarm sim`, **publish** the plan, and wake the
//! members the broadcast's schedule names (those due right after it) and,
//! if no one waits for it, the coordinator (over Zenoh the plan's arrival
//! is the wake-up); then, with no one waiting for it, keep its
//! subscriptions: every agent within `r_cl + SUBSCRIBE_MARGIN` (a
//! subscription costs ~0.23 ms over iceoryx2, a member approaches at most
//! `2 vbar T` per step) is subscribed to ahead of joining the cluster;
//! **stop** on the coordinator's stop command, a termination signal, or
//! when the coordinator is gone (its pid on this host, its liveliness
//! token over Zenoh).
//!
//! Run one agent by hand against a live coordinator:
//! `swarm-agent --run-id ID --agent I --config FILE` — `swarm run
//! --manual-agent I` prints that exact command (with the transport flags).

use clap::Parser;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_config::{Clock, Config, LowerIndex, MissingPlan};
use swarm_control::{
    Controller, Network, Plan, PlanRecord, ProblemDump, Ranker, SolveStatus, StepView, DUMP_FORMAT,
};
use swarm_ipc::cutoff::{self, ClockMap};
use swarm_ipc::verdict::{Verdict, VerdictOp};
use swarm_ipc::{
    AgentPorts, AgentTransport, PlanMsg, RunNamespace, SwarmStateMsg, TransportArgs, TransportKind,
    AGENT_FAILED, COMMAND_STOP, MAX_HORIZON,
};
use swarm_model::{Mode, State};

/// Extra radius beyond r_cl within which an agent subscribes to plans in
/// advance: two agents close in by at most `2 vbar T` = 2 mm per step at the
/// paper's parameters, so 0.1 m is 50 steps of warning for a subscription
/// that takes one. (Every neighbour in the shell costs a plan reader,
/// ~0.23 ms: `swarm-ipc` example `connect_cost`; 0.3 m more than doubled
/// the connections of a packed swarm.)
pub const SUBSCRIBE_MARGIN: f64 = 0.1;
/// Beyond r_cl + this, a subscription is dropped (hysteresis of 0.3 m).
pub const UNSUBSCRIBE_MARGIN: f64 = 0.4;
/// An agent reviews its subscriptions every this many steps (agent i at
/// the steps k with k = i mod this, so the swarm's reviews are spread out):
/// the review is a distance to every agent of the swarm, n per agent-step,
/// and the margin leaves ~50 steps of warning, so a review every 8 steps
/// still subscribes ~40 steps ahead. After its first step an agent reviews
/// at once (the start of a realtime run has no time to spare). A member that joins the cluster
/// unsubscribed anyway is subscribed to on the spot (correct, only slower).
pub const KEEP_PERIOD: u64 = 8;

/// Command line of `swarm-agent`.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "swarm-agent",
    about = "One UAV of a swarm: solves its local switching MPC every step and talks to its cluster over iceoryx2 or Zenoh.",
    long_about = "One UAV of a swarm: solves its local switching MPC every step and talks to its cluster over iceoryx2 (one host) or Zenoh (--transport zenoh, several hosts).\n\n\
Normally started by `swarm run`. To run one agent by hand (under a debugger, or with its own log level), start the \
swarm with `swarm run --manual-agent I`: it starts every other process, waits for agent I, and prints the exact \
command line to use, e.g.\n\n  swarm-agent --run-id RUN --agent I --config runs/x.partial/config.toml --log-level debug\n\n\
The agent opens the run's iceoryx2 namespace (derived from --run-id), says hello, plans every step until the \
coordinator says stop, and exits 0; it exits 1 if the coordinator disappears."
)]
pub struct AgentArgs {
    /// Run id (names the iceoryx2 namespace of the run).
    #[arg(long)]
    pub run_id: String,
    /// This agent's index, 0-based.
    #[arg(long)]
    pub agent: usize,
    /// The run's resolved configuration (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Root of the run's iceoryx2 files (default: /dev/shm/swarm-iox2).
    #[arg(long)]
    pub ipc_base: Option<String>,
    /// PID of the coordinator; the agent exits when it is gone.
    #[arg(long)]
    pub coordinator_pid: Option<u32>,
    /// Dump this agent's local problem at this step into --dump-dir.
    #[arg(long, requires = "dump_dir")]
    pub dump_step: Option<u64>,
    /// Directory for --dump-step.
    #[arg(long)]
    pub dump_dir: Option<PathBuf>,
    /// Log level (error, warn, info, debug, trace); RUST_LOG overrides.
    #[arg(long, default_value = "warn")]
    pub log_level: String,
    /// Give up if the coordinator's services do not appear within this many seconds.
    #[arg(long, default_value_t = 30.0)]
    pub open_timeout_s: f64,
    /// Linux scheduling policy of this process: batch (SCHED_BATCH: the
    /// agents it wakes do not preempt it; the default), normal (keep the
    /// inherited policy, normally SCHED_OTHER) or fifo (SCHED_FIFO at
    /// priority 1, which the coordinator then raises by the agent's place
    /// in each step's dependency graph; needs root, CAP_SYS_NICE or
    /// `ulimit -r 49`).
    #[arg(long, value_enum, default_value_t = Scheduling::Batch)]
    pub scheduling: Scheduling,
    /// The transport and, for Zenoh, the session (`--zenoh-mode` default:
    /// client; `--zenoh-connect` the coordinator's endpoint).
    #[command(flatten)]
    pub transport: TransportArgs,
}

pub use swarm_sched::Scheduling;

/// Why an agent stopped other than by the coordinator's command (the
/// transport failed or the coordinator is gone: `Failed`).
pub type AgentError = swarm_config::ProcessError;

/// Where an agent's time goes, summed over its steps (logged at `info` when
/// it stops; `swarm run --process-log-level info` shows it per agent).
#[derive(Debug, Default, Clone, Copy)]
pub struct StepTimes {
    /// Steps planned.
    pub steps: u64,
    /// Validating and decoding the state broadcast.
    pub decode: Duration,
    /// Ranks and dependencies (and subscribing to a dependency not yet subscribed).
    pub prepare: Duration,
    /// Creating plan subscriptions for new neighbours.
    pub connect: Duration,
    /// Number of neighbours connected.
    pub connects: u64,
    /// Waiting for the plans of the members that solve earlier.
    pub wait: Duration,
    /// Assembling the local problem.
    pub build: Duration,
    /// The solver call alone.
    pub solve: Duration,
    /// Encoding, publishing and waking.
    pub publish: Duration,
    /// Keeping subscriptions after the plan is out (includes most `connect`).
    pub keep: Duration,
    /// Looks at a member's plan queue while waiting.
    pub plan_checks: u64,
    /// Blocking waits for a member's plan.
    pub plan_waits: u64,
    /// Members planned with a stand-in because their plan missed the
    /// realtime cut-off (`swarm_ipc::cutoff`).
    pub cut_members: u64,
}

impl StepTimes {
    fn log(&self) {
        let per = |d: Duration| d.as_secs_f64() * 1e6 / self.steps.max(1) as f64;
        tracing::info!(
            steps = self.steps,
            decode_us = per(self.decode),
            prepare_us = per(self.prepare),
            connect_us = per(self.connect),
            connects = self.connects,
            wait_us = per(self.wait),
            build_us = per(self.build),
            solve_us = per(self.solve),
            publish_us = per(self.publish),
            keep_us = per(self.keep),
            plan_checks = self.plan_checks as f64 / self.steps.max(1) as f64,
            plan_waits = self.plan_waits as f64 / self.steps.max(1) as f64,
            cut_members = self.cut_members,
            "mean time per step"
        );
    }
}

/// Is a process with this PID alive?
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks for existence and permission.
    let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// The swarm as one broadcast describes it.
#[derive(Debug, Default, Clone)]
pub struct Decoded {
    /// Step k.
    pub step: u64,
    /// Measured states.
    pub states: Vec<State>,
    /// Failed flags.
    pub failed: Vec<bool>,
    /// Previous plans' modes.
    pub previous: Vec<Vec<Mode>>,
    /// The agents this agent wakes after publishing (its entry's wake set).
    pub wake: Vec<usize>,
    /// Whether it wakes the coordinator after publishing.
    pub wake_coordinator: bool,
    /// Per agent: its entry's spin flag (a serial stretch of the graph).
    pub spins: Vec<bool>,
    /// The obstacles at this step.
    pub obstacles: Vec<swarm_control::ObstacleState>,
    /// The step's plan cut-off in the coordinator's time base (0: none;
    /// `swarm_ipc::cutoff`).
    pub cutoff_ns: u64,
    /// This agent's clock in the coordinator's time base.
    pub clock: ClockMap,
    /// When this agent received the broadcast (coordinator's time base).
    pub woken_ns: u64,
    /// The sampling period T (the cut-off's grace is a fraction of it).
    pub period: Duration,
    /// On this agent's clock: when, still waiting for members, it publishes
    /// its waiting marker (`C + g`), and when it stops waiting for the
    /// missing members without one (`C + 2g`); 0: no cut-off, it waits as
    /// long as the step lasts (`swarm_ipc::cutoff`).
    pub marker_at_ns: u64,
    /// See `marker_at_ns`.
    pub release_at_ns: u64,
    /// The cut-off is decided by the shared verdict words
    /// (`swarm_ipc::verdict`: realtime on one host), not by markers.
    pub verdicts: bool,
}

/// Decode a state broadcast for agent `me` into `d`, reusing its
/// allocations (the agent decodes every step; at n = 150 fresh vectors per
/// step made the allocator a sizeable share of an agent's time). Unknown
/// mode indices become "no previous plan"; `me`'s wake set and flags are
/// taken from its entry.
///
/// Previous plans are decoded only with `previous_within = Some(r_cl)`, and
/// then for `me`'s cluster only (the agents within `r_cl`, eq. 12); every
/// other entry is left empty. The local problem uses a previous plan only
/// under `lower_index = shifted-plan`, and only a member's (at n = 150
/// decoding all of them was ~4% of the machine).
pub fn decode_state_into(
    msg: &SwarmStateMsg,
    horizon: usize,
    me: usize,
    previous_within: Option<f64>,
    d: &mut Decoded,
) {
    let n = (msg.n_agents as usize).min(msg.agents.len());
    d.step = msg.step;
    d.cutoff_ns = msg.cutoff_ns;
    d.states.clear();
    d.failed.clear();
    d.spins.clear();
    d.previous.resize_with(n, Vec::new);
    d.previous.truncate(n);
    for a in &msg.agents[..n] {
        d.states.push(a.state);
        d.failed.push(a.status == AGENT_FAILED);
        d.spins.push(a.spins());
    }
    let centre = d.states.get(me).map(swarm_model::position);
    for (j, (a, prev)) in msg.agents[..n]
        .iter()
        .zip(d.previous.iter_mut())
        .enumerate()
    {
        prev.clear();
        let member = match (centre, previous_within) {
            (Some(c), Some(r_cl)) => {
                j != me && swarm_model::distance(&c, &swarm_model::position(&d.states[j])) <= r_cl
            }
            _ => false,
        };
        if !member {
            continue;
        }
        for &m in &a.last_modes[..horizon.min(MAX_HORIZON)] {
            match Mode::new(m) {
                Some(mode) => prev.push(mode),
                None => {
                    prev.clear();
                    break;
                }
            }
        }
    }
    d.obstacles.clear();
    d.obstacles.extend(
        msg.active_obstacles()
            .iter()
            .map(|o| swarm_control::ObstacleState {
                centre: o.centre,
                velocity: o.velocity,
                radius: o.radius,
            }),
    );
    let own = msg.agents[..n].get(me);
    d.wake.clear();
    if let Some(a) = own {
        d.wake.extend(a.wakes());
    }
    // Without an entry (malformed broadcast) waking the coordinator is the safe choice.
    d.wake_coordinator = own.is_none_or(|a| a.wakes_coordinator());
}

/// An agent's per-step buffers, kept between steps (at n = 150 an agent-step
/// allocated ~70 blocks, among them a 7 KB vector of plan copies that sent
/// glibc into `malloc_consolidate` every step: ~9% of the agents' time).
#[derive(Debug, Default)]
pub struct Scratch {
    /// The members waited for.
    deps: Vec<usize>,
    /// Of `deps`, those whose plan has not arrived.
    missing: Vec<usize>,
    /// Of `deps`, those whose plan missed the cut-off: they are planned
    /// with on their previous plan shifted (`Controller::shifted_into`).
    cut: Vec<usize>,
    /// Of `missing`, those whose waiting marker counts: still waited for.
    marked: Vec<usize>,
    /// Copies of the arrived plans.
    plans: Vec<PlanMsg>,
    /// Members woken before the solve.
    early: Vec<usize>,
    /// The local problem, rebuilt in place.
    problem: Option<swarm_control::LocalProblem>,
    /// The solve-order ranks of the swarm.
    ranker: Ranker,
    /// Per agent j: the step at which a connection to j's plans was last
    /// refused and the steps to wait before the next try (None: never, or
    /// connected since). See [`connect`].
    refused: Vec<Option<(u64, u64)>>,
}

/// Encode a plan for the wire.
pub fn encode_plan(
    step: u64,
    agent: usize,
    state: &State,
    plan: &Plan,
    solve_time_s: f64,
) -> PlanMsg {
    let mut m = PlanMsg::hello(agent as u32);
    m.step = step;
    m.horizon = plan.modes.len() as u32;
    m.status = plan.status.code();
    for (t, mode) in plan.modes.iter().enumerate().take(MAX_HORIZON) {
        m.modes[t] = mode.index();
    }
    for (t, x) in plan.predicted.iter().enumerate().take(MAX_HORIZON) {
        m.predicted[t] = *x;
    }
    m.solve_time_s = solve_time_s;
    m.cost = plan.cost;
    m.state = *state;
    m
}

/// The predicted positions of a received plan, appended to `out`.
pub fn plan_positions_into(m: &PlanMsg, out: &mut Vec<[f64; 3]>) {
    let h = (m.horizon as usize).min(MAX_HORIZON);
    out.extend(m.predicted[..h].iter().map(|x| [x[0], x[1], x[2]]));
}

/// How long an agent on a serial stretch of the dependency graph busy-polls
/// for the plans it waits for before it blocks (see [`swarm_ipc::FLAG_SPIN`]).
pub const SPIN_BUDGET: Duration = Duration::from_micros(50);

/// What an agent is told besides the configuration.
#[derive(Debug, Clone, Default)]
pub struct AgentParams {
    /// This agent's index.
    pub agent: usize,
    /// The run id (in problem dumps).
    pub run_id: String,
    /// The coordinator's pid on this host: the agent exits when it is gone
    /// (None: only the transport can tell, e.g. across hosts).
    pub coordinator_pid: Option<u32>,
    /// Dump the local problem at this step ...
    pub dump_step: Option<u64>,
    /// ... into this directory.
    pub dump_dir: Option<PathBuf>,
}

/// Whether the coordinator is still there: its pid (if on this host) and
/// what the transport knows (Zenoh: its liveliness token).
fn coordinator_alive<T: AgentTransport>(t: &mut T, p: &AgentParams) -> bool {
    p.coordinator_pid.is_none_or(process_alive) && t.coordinator_alive()
}

/// What one [`Agent::step`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Planned and published step k.
    Planned(u64),
    /// A broadcast was ignored (malformed, not newer, or skipped because a
    /// newer one came while waiting for the members' plans).
    Skipped,
    /// No broadcast within the wait.
    Idle,
    /// The coordinator said stop.
    Stopped,
}

/// One UAV over transport `T` (iceoryx2, Zenoh or in memory).
///
/// **Lifecycle** (driven by [`run`], or by a test on a thread):
/// [`Agent::new`] (configuration and transport; the transport said hello
/// when it was opened) → [`Agent::start`] (scheduling policy, log) →
/// [`Agent::step`] for every broadcast: decode and validate it, form the
/// cluster (eq. 12), wait for the plans of the members that solve earlier
/// (each validated, [`swarm_ipc::validate::check_plan`]), solve the local
/// problem (eq. 16) with the same code as `swarm sim`, publish, wake the
/// members the schedule names, keep the subscriptions → [`Agent::stop`]
/// on the coordinator's stop command (exit 0), a signal or a vanished
/// coordinator (exit 1).
pub struct Agent<T: AgentTransport> {
    t: T,
    ctl: Controller,
    params: AgentParams,
    n: usize,
    last_step: Option<u64>,
    /// A newer broadcast seen while planning, and when it was received.
    newer: Option<(T::State, u64)>,
    times: StepTimes,
    /// The sampling period T (the cut-off's grace is a fraction of it).
    period: Duration,
    view: Decoded,
    scratch: Scratch,
    previous_within: Option<f64>,
    /// The transport has verdict words (`swarm_ipc::verdict`: one host).
    has_verdicts: bool,
    /// The imperfect network's rule, applied to the members' plans
    /// (`swarm_control::network`); None for a perfect network.
    net: Option<Network>,
}

impl<T: AgentTransport> Agent<T> {
    /// Agent `params.agent` of the run `cfg` over `t`.
    pub fn new(cfg: &Config, params: AgentParams, t: T) -> Result<Self, AgentError> {
        cfg.validate()
            .map_err(|e| AgentError::Invalid(e.to_string()))?;
        if params.agent >= cfg.agents {
            return Err(AgentError::Invalid(format!(
                "invalid --agent {}: the swarm has agents 0..{}",
                params.agent,
                cfg.agents - 1
            )));
        }
        if t.n() != cfg.agents || t.agent() != params.agent {
            return Err(AgentError::Invalid(format!(
                "the transport is agent {} of {}, the configuration agent {} of {}",
                t.agent(),
                t.n(),
                params.agent,
                cfg.agents
            )));
        }
        let ctl = Controller::new(cfg);
        let net = Network::new(cfg);
        // Members' previous plans are needed by the shifted assumptions
        // only: `shifted-plan`, the imperfect network's `shifted`, and the
        // realtime clock's stand-in for a member that misses the cut-off.
        let shifted_stand_in = net.is_some_and(|n| n.missing == MissingPlan::Shifted);
        let previous_within = (ctl.lower_index == LowerIndex::ShiftedPlan
            || shifted_stand_in
            || cfg.clock == Clock::Realtime)
            .then_some(ctl.r_cl);
        let has_verdicts = t.verdict(params.agent, 0, VerdictOp::Read).is_some();
        Ok(Agent {
            t,
            ctl,
            n: cfg.agents,
            params,
            last_step: None,
            newer: None,
            times: StepTimes::default(),
            period: Duration::from_secs_f64(cfg.dt),
            view: Decoded::default(),
            scratch: Scratch::default(),
            previous_within,
            has_verdicts,
            net,
        })
    }

    /// Joins the run (the process's scheduling policy was switched before
    /// its transport opened: [`switch_scheduling`]).
    pub fn start(&mut self) {
        tracing::info!("joined run {}", self.params.run_id);
    }

    /// The transport.
    pub fn transport(&self) -> &T {
        &self.t
    }

    /// Where the agent's time went so far.
    pub fn times(&self) -> StepTimes {
        self.times
    }

    /// Handles the next broadcast (waiting at most `wait` for one).
    pub fn step(&mut self, wait: Duration) -> Result<Progress, AgentError> {
        let me = self.params.agent;
        let n = self.n;
        let next = match self.newer.take() {
            Some(s) => Ok(Some(s)),
            None => self
                .t
                .wait_state(wait)
                .map(|s| s.map(|s| (s, cutoff::monotonic_ns()))),
        };
        let (sample, received_ns) = match next {
            Ok(Some(s)) => s,
            Ok(None) => {
                if !coordinator_alive(&mut self.t, &self.params) {
                    return Err(AgentError::Failed(format!(
                        "agent {me}: the coordinator is gone; exiting"
                    )));
                }
                return Ok(Progress::Idle);
            }
            Err(e) if e.is_termination() => return Err(AgentError::Terminated),
            Err(e) => return Err(AgentError::Failed(format!("agent {me}: {e}"))),
        };
        if sample.command == COMMAND_STOP {
            tracing::info!("stop received");
            return Ok(Progress::Stopped);
        }
        if self.last_step.is_some_and(|s| sample.step <= s) {
            return Ok(Progress::Skipped);
        }
        let t_decode = Instant::now();
        if let Err(why) = swarm_ipc::validate::check_state(&sample, n, self.ctl.horizon) {
            tracing::warn!(step = sample.step, "state broadcast rejected: {why}");
            return Ok(Progress::Skipped);
        }
        decode_state_into(
            &sample,
            self.ctl.horizon,
            me,
            self.previous_within,
            &mut self.view,
        );
        drop(sample);
        let cut = self.view.cutoff_ns;
        self.view.clock = if cut == 0 || self.t.shares_clock() {
            ClockMap::SHARED
        } else {
            ClockMap::from_receipt(received_ns, cut, self.period)
        };
        self.view.woken_ns = self.view.clock.to_coordinator(received_ns);
        self.view.period = self.period;
        self.view.verdicts = cut != 0 && self.has_verdicts;
        (self.view.marker_at_ns, self.view.release_at_ns) = if cut == 0 {
            (0, 0)
        } else {
            let c = &self.view.clock;
            (
                c.to_local(cutoff::marker_time(cut, self.period)),
                c.to_local(cutoff::release_deadline(cut, self.period)),
            )
        };
        if self.view.states.len() != n {
            tracing::warn!(
                n = self.view.states.len(),
                "broadcast with the wrong swarm size ignored"
            );
            return Ok(Progress::Skipped);
        }
        let k = self.view.step;
        self.last_step = Some(k);
        let step_span = tracing::debug_span!("step", agent = me, step = k);
        let _s = step_span.enter();
        self.times.decode += t_decode.elapsed();
        let planned = self.times.steps;
        self.newer = plan_step(
            &mut self.t,
            &self.ctl,
            self.net.as_ref(),
            &self.params,
            &self.view,
            &mut self.times,
            &mut self.scratch,
        )?;
        Ok(if self.times.steps > planned {
            Progress::Planned(k)
        } else {
            Progress::Skipped
        })
    }

    /// Steps until the coordinator says stop.
    pub fn run_to_stop(&mut self) -> Result<(), AgentError> {
        loop {
            if self.step(Duration::from_millis(200))? == Progress::Stopped {
                return Ok(());
            }
        }
    }

    /// Ends the agent: logs where its time went.
    pub fn stop(self) {
        self.times.log();
    }
}

/// Switches this process to `scheduling` (slower, never wrong, if refused)
/// and, under the fair policies, asks for the short time slice
/// ([`swarm_sched::SHORT_SLICE`]: picked sooner after a wake-up on a busy
/// core). Called before the transport opens, so that the agent is under its
/// policy from its first step on.
pub fn switch_scheduling(scheduling: Scheduling) {
    if let Err(e) = scheduling.apply() {
        tracing::warn!(
            "cannot switch to --scheduling {}: {e}; running under the inherited policy",
            scheduling.as_str()
        );
    }
    swarm_sched::use_short_slice();
}

/// Run one agent until the coordinator says stop.
pub fn run(args: &AgentArgs) -> Result<(), AgentError> {
    swarm_ipc::quiet_iceoryx2_log();
    // Read only if no other user could have written or replaced it.
    let cfg = swarm_ipc::private_file::read_config(&args.config).map_err(AgentError::Invalid)?;
    if args.agent >= cfg.agents {
        return Err(AgentError::Invalid(format!(
            "invalid --agent {}: the swarm has agents 0..{}",
            args.agent,
            cfg.agents - 1
        )));
    }
    args.transport.check().map_err(AgentError::Invalid)?;
    let ns = RunNamespace::of_process(&args.run_id, args.ipc_base.as_deref())
        .map_err(|e| AgentError::Invalid(e.to_string()))?;
    let me = args.agent;
    let n = cfg.agents;
    let span = tracing::info_span!("agent", agent = me);
    let _g = span.enter();
    let params = AgentParams {
        agent: me,
        run_id: args.run_id.clone(),
        coordinator_pid: args.coordinator_pid,
        dump_step: args.dump_step,
        dump_dir: args.dump_dir.clone(),
    };
    let open_timeout = Duration::from_secs_f64(args.open_timeout_s);
    switch_scheduling(args.scheduling);
    match args.transport.transport {
        TransportKind::Iceoryx2 => {
            let ports = AgentPorts::open_timeout(&ns, me, n, open_timeout).map_err(|e| {
                AgentError::Failed(format!("agent {me}: cannot join run {}: {e}", args.run_id))
            })?;
            drive(&cfg, params, ports)
        }
        TransportKind::Zenoh => run_zenoh(&cfg, params, args, open_timeout),
    }
}

#[cfg(feature = "zenoh")]
fn run_zenoh(
    cfg: &Config,
    params: AgentParams,
    args: &AgentArgs,
    open_timeout: Duration,
) -> Result<(), AgentError> {
    let settings = swarm_zenoh::Settings::from_args(&args.transport, swarm_ipc::ZenohMode::Client)
        .map_err(|e| AgentError::Invalid(e.to_string()))?;
    let me = params.agent;
    let t = swarm_zenoh::ZenohAgent::open(&args.run_id, me, cfg.agents, &settings, open_timeout)
        .map_err(|e| {
            if e.is_invalid_input() {
                AgentError::Invalid(e.to_string())
            } else {
                AgentError::Failed(format!("agent {me}: cannot join run {}: {e}", args.run_id))
            }
        })?;
    drive(cfg, params, t)
}

#[cfg(not(feature = "zenoh"))]
fn run_zenoh(
    _cfg: &Config,
    _params: AgentParams,
    _args: &AgentArgs,
    _open_timeout: Duration,
) -> Result<(), AgentError> {
    Err(AgentError::Invalid(
        "invalid --transport zenoh: this build has no Zenoh transport (built without the `zenoh` feature)"
            .into(),
    ))
}

/// The lifecycle of [`Agent`] over transport `t`.
fn drive<T: AgentTransport>(cfg: &Config, params: AgentParams, t: T) -> Result<(), AgentError> {
    let mut agent = Agent::new(cfg, params, t)?;
    agent.start();
    let outcome = agent.run_to_stop();
    agent.stop();
    outcome
}

/// At or after the cut-off: the missing members the coordinator has
/// sealed as late (`swarm_ipc::verdict`) are moved to `cut` (planned with
/// on their previous plan shifted, as the coordinator applies them); the
/// held, committed or not yet sealed ones are still waited for (the
/// coordinator wakes every agent without a plan once it has sealed).
fn drop_cut_members<T: AgentTransport>(
    ports: &T,
    step: u64,
    missing: &mut Vec<usize>,
    cut: &mut Vec<usize>,
) {
    let before = cut.len();
    missing.retain(|&j| {
        let keep = ports.verdict(j, step, VerdictOp::Read) != Some(Verdict::Cut);
        if !keep {
            cut.push(j);
        }
        keep
    });
    if cut.len() > before {
        tracing::debug!(
            step,
            members = ?&cut[before..],
            "members cut at the cut-off; planning with their previous plans shifted"
        );
    }
}

/// Plans step `d.step` (see [`Agent::step`]): waits for the members that
/// solve earlier, solves, publishes, wakes, keeps the subscriptions.
/// Returns a newer broadcast (and when it was received) when the
/// coordinator moved on meanwhile.
///
/// Realtime (the broadcast carries a cut-off C): on one host the verdict
/// words decide (`swarm_ipc::verdict`): the agent commits its plan before
/// publishing it and each plan it takes; after C it stops waiting for the
/// members the coordinator cut, and keeps waiting for the held ones. Without verdict
/// words (Zenoh) a member's plan counts only by
/// `swarm_ipc::cutoff::plan_counts`; still waiting at `C + g` the agent
/// publishes its waiting marker, and at `C + 2g` it stops waiting for the
/// missing members without a marker. Every member whose plan does not
/// count is planned with on its previous plan shifted by one step, which
/// is what the coordinator applies to it for the miss.
fn plan_step<T: AgentTransport>(
    ports: &mut T,
    ctl: &Controller,
    net: Option<&Network>,
    args: &AgentParams,
    d: &Decoded,
    times: &mut StepTimes,
    scratch: &mut Scratch,
) -> Result<Option<(T::State, u64)>, AgentError> {
    let Scratch {
        deps,
        missing,
        cut,
        marked,
        plans,
        early,
        problem,
        ranker,
        refused,
    } = scratch;
    refused.resize(d.states.len(), None);
    let me = args.agent;
    let t_prepare = Instant::now();
    let ranks = ranker.ranks(&d.states, ctl.order);
    let view = StepView {
        step: d.step,
        states: &d.states,
        ranks,
        failed: &d.failed,
        previous: &d.previous,
    };
    ctl.dependencies_into(&view, me, deps);
    // The members waited for must be subscribed now (normally they are:
    // `keep_plan_readers` connected them steps ago, off the critical path).
    // One that cannot be (the transport refuses: e.g. every iceoryx2 reader
    // slot of its board taken by another process) is not waited for: it is
    // held still at its measured position in the problem, and the plan says
    // how many such members it had (`PlanMsg::unread`).
    let mut unread = 0usize;
    for &j in deps.iter() {
        if !ports.has_plan_reader(j) && !connect(ports, me, j, d.step, refused, times) {
            unread += 1;
        }
    }
    times.prepare += t_prepare.elapsed();
    // The plans of the members waited for (copies of the messages: their
    // predicted positions are extracted once, when the problem is built).
    plans.clear();
    missing.clear();
    cut.clear();
    marked.clear();
    // This agent's waiting marker of this step, if it published one.
    let mut released_ns = 0u64;
    missing.extend(deps.iter().copied().filter(|&j| ports.has_plan_reader(j)));
    let verdicts = d.verdicts;
    let started = Instant::now();
    let spin = d.spins.get(me).copied().unwrap_or(false);
    while !missing.is_empty() {
        // In place: a spinning agent runs this loop many times per step.
        let mut failure = None;
        missing.retain(|&j| {
            if failure.is_some() {
                return true;
            }
            times.plan_checks += 1;
            match ports.latest_plan(j) {
                Ok(Some(p)) if p.step == d.step && p.is_waiting_marker() => {
                    // Blocked behind a late member itself: its plan follows.
                    if !verdicts
                        && cutoff::marker_counts(p.released_ns, d.cutoff_ns, d.period)
                        && !marked.contains(&j)
                    {
                        marked.push(j);
                    }
                    true
                }
                Ok(Some(p))
                    if p.step == d.step
                        && !verdicts
                        && !cutoff::plan_counts(&p, d.cutoff_ns, d.period) =>
                {
                    // Too late: the coordinator counts it as a miss and
                    // applies j's previous plan shifted, so do we.
                    tracing::debug!(from = j, step = d.step, "member's plan missed the cut-off");
                    cut.push(j);
                    false
                }
                Ok(Some(p)) if p.step == d.step => {
                    match swarm_ipc::validate::check_plan(
                        &p,
                        j,
                        d.step,
                        ctl.horizon,
                        &d.states[j],
                        &ctl.model,
                    ) {
                        Ok(_)
                            if verdicts
                                && ports.verdict(j, d.step, VerdictOp::Commit)
                                    == Some(Verdict::Cut) =>
                        {
                            tracing::debug!(
                                from = j,
                                step = d.step,
                                "member's plan came after its seal"
                            );
                            cut.push(j);
                            false
                        }
                        Ok(_) => {
                            plans.push(p);
                            false
                        }
                        Err(why) => {
                            tracing::warn!(from = j, step = d.step, "plan rejected: {why}");
                            true
                        }
                    }
                }
                Ok(_) => true,
                Err(e) => {
                    failure = Some(e);
                    true
                }
            }
        });
        if let Some(e) = failure {
            return Err(AgentError::Failed(format!("agent {me}: {e}")));
        }
        if missing.is_empty() {
            break;
        }
        // On a serial stretch the member we wait for is solving on the other
        // core right now: poll its plan in shared memory for a moment rather
        // than pay a blocking wake-up.
        if spin && started.elapsed() < SPIN_BUDGET {
            std::hint::spin_loop();
            continue;
        }
        let mut wait = Duration::from_millis(200);
        if verdicts {
            if cutoff::monotonic_ns() >= d.cutoff_ns {
                drop_cut_members(ports, d.step, missing, cut);
                if missing.is_empty() {
                    break;
                }
            }
        } else if d.marker_at_ns != 0 {
            let mut now = cutoff::monotonic_ns();
            if released_ns == 0 && now >= d.marker_at_ns {
                // Still waiting past the cut-off: say so, so that the
                // members waiting for this agent keep waiting for it.
                let mut marker = PlanMsg::hello(me as u32);
                marker.step = d.step;
                marker.status = swarm_ipc::PLAN_WAITING;
                marker.woken_ns = d.woken_ns;
                released_ns = d.clock.to_coordinator(now).max(1);
                marker.released_ns = released_ns;
                ports
                    .publish_plan(&marker)
                    .map_err(|e| AgentError::Failed(format!("agent {me}: {e}")))?;
                now = cutoff::monotonic_ns();
            }
            if now >= d.release_at_ns {
                // The missing members without a marker are late: planned
                // with on their previous plan shifted, as the coordinator will.
                let before = cut.len();
                missing.retain(|j| {
                    let keep = marked.contains(j);
                    if !keep {
                        cut.push(*j);
                    }
                    keep
                });
                if cut.len() > before {
                    tracing::debug!(
                        step = d.step,
                        members = ?&cut[before..],
                        "members' plans missed the cut-off; planning with their previous plans shifted"
                    );
                }
                if missing.is_empty() {
                    break;
                }
            } else {
                let next = if released_ns == 0 {
                    d.marker_at_ns
                } else {
                    d.release_at_ns
                };
                wait = wait.min(Duration::from_nanos(next.saturating_sub(now)));
            }
        }
        times.plan_waits += 1;
        match ports.wait_woken(wait) {
            Ok(_) => {}
            Err(e) if e.is_termination() => return Err(AgentError::Terminated),
            Err(e) => return Err(AgentError::Failed(format!("agent {me}: {e}"))),
        }
        if started.elapsed() > Duration::from_millis(500) && !coordinator_alive(ports, args) {
            return Err(AgentError::Failed(format!(
                "agent {me}: the coordinator is gone; exiting"
            )));
        }
        // A newer broadcast means the coordinator moved on (realtime clock): skip this step.
        if let Ok(Some(s)) = ports.try_state() {
            if s.step > d.step || s.command == COMMAND_STOP {
                tracing::debug!(
                    newer = s.step,
                    "a newer step started before the plans arrived; skipping"
                );
                return Ok(Some((s, cutoff::monotonic_ns())));
            }
        }
    }
    times.wait += started.elapsed();
    times.cut_members += cut.len() as u64;
    // Members on a serial stretch are woken now, before the solve, so they
    // are up and polling when the plan lands (they are woken again after it).
    early.clear();
    early.extend(
        d.wake
            .iter()
            .copied()
            .filter(|&j| d.spins.get(j).copied().unwrap_or(false)),
    );
    if !early.is_empty() {
        ports
            .wake_agents(early)
            .map_err(|e| AgentError::Failed(format!("agent {me}: {e}")))?;
    }
    let t_build = Instant::now();
    let plans: &[PlanMsg] = plans;
    let cut: &[usize] = cut;
    let plan_of = |j: usize, out: &mut Vec<[f64; 3]>| {
        // A plan the network delays or loses is not used (`docs/robustness.md`).
        if let Some(net) = net.filter(|n| !n.on_time(j, d.step)) {
            return net.stand_in(&view, j, &ctl.model, ctl.horizon, out);
        }
        // A plan that missed the realtime cut-off: what the coordinator applies.
        if cut.contains(&j) {
            return ctl.shifted_into(&view, j, out);
        }
        match plans.iter().find(|p| p.agent as usize == j) {
            Some(p) => {
                plan_positions_into(p, out);
                true
            }
            None => false,
        }
    };
    let pb = match problem {
        Some(pb) => {
            ctl.build_problem_into(&view, me, &plan_of, pb);
            pb
        }
        None => problem.insert(ctl.build_problem(&view, me, &|j| {
            let mut out = Vec::new();
            plan_of(j, &mut out).then_some(out)
        })),
    };
    if !d.obstacles.is_empty() {
        ctl.add_obstacles(pb, &d.obstacles);
    }
    let t0 = Instant::now();
    times.build += t0 - t_build;
    let plan = ctl.solve(pb);
    let solve_time = t0.elapsed();
    times.solve += solve_time;
    let dt = solve_time.as_secs_f64();
    let t_publish = Instant::now();
    if plan.status == SolveStatus::InfeasibleFallback {
        tracing::warn!(
            agent = me,
            step = d.step,
            "no feasible sequence: applying the max-min-distance fallback"
        );
    }
    if let (Some(k), Some(dir)) = (args.dump_step, &args.dump_dir) {
        if k == d.step {
            let dump = ProblemDump {
                format: DUMP_FORMAT.into(),
                note: format!("agent {me} at step {k} of run {} (swarm run)", args.run_id),
                problem: pb.clone(),
                applied: Some(PlanRecord::from(&plan)),
            };
            let path = dir.join(format!("problem-agent{me}-step{k}.json"));
            if let Err(e) = std::fs::write(
                &path,
                serde_json::to_string_pretty(&dump).unwrap_or_default(),
            ) {
                tracing::error!("cannot write {}: {e}", path.display());
            }
        }
    }
    let mut msg = encode_plan(d.step, me, &d.states[me], &plan, dt);
    msg.unread = unread.min(u8::MAX as usize) as u8;
    msg.woken_ns = d.woken_ns;
    msg.released_ns = released_ns;
    // Past the cut-off or not, the plan goes out stamped (and committed):
    // the coordinator decides.
    if verdicts && ports.verdict(me, d.step, VerdictOp::Commit) == Some(Verdict::Cut) {
        tracing::debug!(
            step = d.step,
            "own plan sealed out: it will count as a miss"
        );
    }
    msg.published_ns = d.clock.to_coordinator(cutoff::monotonic_ns());
    ports
        .publish_plan(&msg)
        .map_err(|e| AgentError::Failed(format!("agent {me}: {e}")))?;
    // Wake the members due right after me (the broadcast's schedule), and
    // the coordinator if no one waits for me.
    ports
        .wake_agents(&d.wake)
        .map_err(|e| AgentError::Failed(format!("agent {me}: {e}")))?;
    if d.wake_coordinator {
        ports
            .wake_coordinator_after(d.step)
            .map_err(|e| AgentError::Failed(format!("agent {me}: {e}")))?;
    }
    times.publish += t_publish.elapsed();
    times.steps += 1;
    // With the plan out, nobody waits for this agent: now is the time to
    // connect to newcomers (a subscription costs ~0.23 ms).
    // (And after the first step planned: everyone within reach at once.)
    if times.steps == 1 || d.step % KEEP_PERIOD == me as u64 % KEEP_PERIOD {
        let t_keep = Instant::now();
        keep_plan_readers(ports, ctl.r_cl, d, me, refused, times);
        times.keep += t_keep.elapsed();
    }
    tracing::debug!(
        mode = plan.modes[0].index(),
        solve_us = dt * 1e6,
        "published"
    );
    Ok(None)
}

/// After a refused connection, how many steps an agent waits before it
/// tries that neighbour again; the wait doubles with every refusal up to
/// [`MAX_RECONNECT_GAP`]. (A refusal for want of a reader slot costs about
/// as much as a connection, ~0.2 ms; opening a board whose shared memory
/// was overwritten fails only after iceoryx2 has waited for it, tens of
/// milliseconds, and keeps failing for the rest of the run.)
pub const RECONNECT_PERIOD: u64 = KEEP_PERIOD;
/// Longest wait between two connection attempts to one neighbour, in steps.
pub const MAX_RECONNECT_GAP: u64 = 1024;

/// Subscribes to the plans of agent `j` (wake-ups need no connection: the
/// run's wake board reaches every agent). Returns whether it is subscribed.
/// A refusal (every reader slot of j's board taken, e.g. by another
/// process of the user; no file descriptor left) is logged once, not fatal:
/// the agent plans with j held still until a later attempt succeeds
/// (after [`RECONNECT_PERIOD`] steps, then twice as many each time, at
/// most [`MAX_RECONNECT_GAP`]).
fn connect<T: AgentTransport>(
    ports: &mut T,
    me: usize,
    j: usize,
    step: u64,
    refused: &mut [Option<(u64, u64)>],
    times: &mut StepTimes,
) -> bool {
    if let Some((at, gap)) = refused.get(j).copied().flatten() {
        if step < at.saturating_add(gap) {
            return false;
        }
    }
    let t_connect = Instant::now();
    let result = ports.open_plan_reader(j);
    times.connect += t_connect.elapsed();
    match result {
        Ok(()) => {
            times.connects += 1;
            if let Some(r) = refused.get_mut(j) {
                if r.take().is_some() {
                    tracing::warn!(
                        agent = me,
                        step,
                        neighbour = j,
                        "connected to agent {j}'s plans at last"
                    );
                }
            }
            true
        }
        Err(e) => {
            if let Some(r) = refused.get_mut(j) {
                let gap = match *r {
                    None => {
                        tracing::error!(
                            agent = me,
                            step,
                            neighbour = j,
                            "cannot read agent {j}'s plans ({e}); planning with it held still until a reader is free"
                        );
                        RECONNECT_PERIOD
                    }
                    Some((_, gap)) => gap.saturating_mul(2).min(MAX_RECONNECT_GAP),
                };
                *r = Some((step, gap));
            }
            false
        }
    }
}

/// Keeps subscriptions to everyone within `r_cl + SUBSCRIBE_MARGIN` (they
/// may join the cluster soon) and drops those beyond `r_cl +
/// UNSUBSCRIBE_MARGIN`.
fn keep_plan_readers<T: AgentTransport>(
    ports: &mut T,
    r_cl: f64,
    d: &Decoded,
    me: usize,
    refused: &mut [Option<(u64, u64)>],
    times: &mut StepTimes,
) {
    let pi = swarm_model::position(&d.states[me]);
    for (j, xj) in d.states.iter().enumerate() {
        if j == me {
            continue;
        }
        let dj = swarm_model::distance(&pi, &swarm_model::position(xj));
        let subscribed = ports.has_plan_reader(j);
        if dj <= r_cl + SUBSCRIBE_MARGIN && !subscribed {
            connect(ports, me, j, d.step, refused, times);
        } else if dj > r_cl + UNSUBSCRIBE_MARGIN && subscribed {
            ports.close_plan_reader(j);
        }
    }
}

/// Entry point of the `swarm-agent` binary.
pub fn main_entry() -> std::process::ExitCode {
    let args = AgentArgs::parse();
    swarm_ipc::init_logging(&args.log_level, true);
    use swarm_config::HasExitKind;
    match run(&args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            match e {
                AgentError::Terminated => eprintln!("swarm-agent {}: terminated", args.agent),
                _ => eprintln!("error: {e}"),
            }
            std::process::ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A broadcast of agents on the x axis at `xs`, each with the previous
    /// plan `1, 2, 3, ...` of `horizon` modes.
    fn broadcast(xs: &[f64], horizon: usize) -> Box<SwarmStateMsg> {
        let mut msg = Box::new(SwarmStateMsg::ZERO);
        msg.n_agents = xs.len() as u32;
        msg.horizon = horizon as u32;
        for (a, &x) in msg.agents.iter_mut().zip(xs) {
            a.state = [x, 0.0, 0.0, 0.0, 0.0, 0.0];
            for t in 0..horizon {
                a.last_modes[t] = t as u8 + 1;
            }
        }
        msg
    }

    #[test]
    fn previous_plans_are_decoded_for_the_cluster_only_and_only_when_used() {
        let msg = broadcast(&[0.0, 0.5, 1.0, 5.0], 3);
        let mut d = Decoded::default();
        decode_state_into(&msg, 3, 0, Some(1.0), &mut d);
        assert_eq!(d.states.len(), 4);
        assert_eq!(d.states[3][0], 5.0);
        let plan: Vec<Mode> = (1..=3).filter_map(Mode::new).collect();
        assert_eq!(plan.len(), 3);
        // Members (within r_cl, boundary included) keep theirs; the agent
        // itself and the far one get none.
        assert_eq!(d.previous[1], plan);
        assert_eq!(d.previous[2], plan);
        assert!(d.previous[0].is_empty());
        assert!(d.previous[3].is_empty());
        // Reused buffers: a later broadcast from agent 3's side clears what
        // is no longer a member's.
        decode_state_into(&msg, 3, 3, Some(1.0), &mut d);
        assert!(d.previous[1].is_empty() && d.previous[2].is_empty());
        // Without a radius (lower_index = hold) none is decoded.
        decode_state_into(&msg, 3, 0, None, &mut d);
        assert!(d.previous.iter().all(Vec::is_empty));
        assert_eq!(d.states.len(), 4);
    }
}
