//! `swarm-coordinator`: the truth state, the sampling clock and the metrics
//! of a multi-process run (SPEC §5).
//!
//! Lifecycle: **create** and size every service of the run's namespace for n
//! (before any agent starts), print `READY <pid>` on stdout, wait for every
//! agent's hello; then each step k: **broadcast** `x_k` (with each agent's
//! status, previous plan and the step's wake schedule, see
//! `swarm_control::schedule`) and wake the agents that wait for no one,
//! **record** step k-1's metrics while the agents plan, **collect** plans
//! (drained when a sink of the dependency graph wakes the coordinator),
//! **apply** each first mode with eq. 8 (the same `step` as `swarm sim`); at
//! the end record the last step, broadcast stop and write the run directory.
//! A realtime clock that fell behind re-anchors so each step gets a full
//! period.
//!
//! Clocks. `lockstep`: a step waits for every active agent's plan, so the
//! run is deterministic and bit-identical to `swarm sim`; an agent silent for
//! `--agent-timeout-s` is declared failed. `realtime`: a step every T of wall
//! time; a plan not in by the deadline is replaced by the agent's previous
//! plan's next mode (counted in `deadline_misses`), and `--max-misses`
//! consecutive misses declare the agent failed (whether its process died is
//! found out beside the clock, see [`death_watch`]). A failed agent holds still
//! and stays in everyone's clusters as an obstacle; if it delivers a valid
//! plan for the current step again (it was slow, not dead) it rejoins, and
//! both events are listed under `faults`.
//!
//! Scheduling. With `--agent-scheduling fifo` the coordinator runs under
//! `SCHED_FIFO` above every agent and, each step, sets every agent's
//! real-time priority by its height in the step's dependency graph
//! (`swarm_sched`: the agents with the longest chain still waiting on them
//! run first). It acts only on a pid whose `/proc/<pid>/cmdline` is this
//! run's agent of that index. The death watch's thread goes back to the
//! default policy (its node scan is slow and never urgent).

pub mod death_watch;

use clap::Parser;
use death_watch::DeathWatch;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_config::{Clock, Config, Strategy};
use swarm_control::{Controller, Schedule, StepView};
use swarm_ipc::validate::check_plan;
use swarm_ipc::{
    AgentStateMsg, Command, CoordinatorPorts, PlanMsg, RunNamespace, AGENT_ACTIVE, AGENT_FAILED,
    FLAG_SPIN, FLAG_WAKE_COORDINATOR, MAX_HORIZON,
};
use swarm_model::{step, Mode, State};
use swarm_output::{Fault, Summary};
use swarm_sim::{initial_states, Recorder};

/// Command line of `swarm-coordinator`.
#[derive(Parser, Debug, Clone)]
#[command(
    name = "swarm-coordinator",
    about = "Truth state, clock and metrics of a multi-process swarm run (started by `swarm run`)."
)]
pub struct CoordinatorArgs {
    /// Run id (names the iceoryx2 namespace).
    #[arg(long)]
    pub run_id: String,
    /// The run's resolved configuration (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Run directory to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Root of the run's iceoryx2 files (default: /dev/shm/swarm-iox2).
    #[arg(long)]
    pub ipc_base: Option<String>,
    /// Seconds to wait for every agent's hello.
    #[arg(long, default_value_t = 60.0)]
    pub hello_timeout_s: f64,
    /// Lockstep: seconds without a plan before an agent is declared failed.
    #[arg(long, default_value_t = 5.0)]
    pub agent_timeout_s: f64,
    /// Realtime: consecutive deadline misses that declare an agent failed.
    #[arg(long, default_value_t = 3)]
    pub max_misses: u32,
    /// Log level; RUST_LOG overrides.
    #[arg(long, default_value = "warn")]
    pub log_level: String,
    /// The agents' scheduling policy (`swarm-agent --scheduling`): with
    /// fifo the coordinator runs under SCHED_FIFO and sets each agent's
    /// priority by its height in the step's dependency graph; otherwise it
    /// only reads the value.
    #[arg(long, value_enum, default_value_t = swarm_sched::Scheduling::Batch)]
    pub agent_scheduling: swarm_sched::Scheduling,
}

/// Why a coordinator did not complete its run.
#[derive(Debug)]
pub enum CoordinatorError {
    /// Bad configuration or arguments.
    Invalid(String),
    /// Transport or file-system failure.
    Failed(String),
    /// SIGINT/SIGTERM.
    Terminated,
}

impl std::fmt::Display for CoordinatorError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CoordinatorError::Invalid(m) | CoordinatorError::Failed(m) => f.write_str(m),
            CoordinatorError::Terminated => f.write_str("terminated by signal"),
        }
    }
}

fn failed(e: impl std::fmt::Display) -> CoordinatorError {
    CoordinatorError::Failed(e.to_string())
}

/// First liveness check of a step (normal steps finish well before this).
const LIVENESS_FIRST: Duration = Duration::from_millis(30);
/// Liveness checks while a step waits.
const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// Logs and records that agent `d`'s process died at step `k`.
fn record_death(rec: &mut Recorder, d: usize, k: u64) {
    tracing::error!(agent = d, step = k, "agent failed: its process died");
    rec.add_fault(Fault {
        agent: d,
        step: k,
        cause: "process died".into(),
    });
}

fn state_msgs(states: &[State], previous: &[Vec<Mode>], failed: &[bool]) -> Vec<AgentStateMsg> {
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

/// Where the coordinator's wall time goes, summed over its steps (logged at
/// `info` when the run ends; `swarm run --process-log-level info` shows it).
#[derive(Debug, Default, Clone, Copy)]
pub struct ClockTimes {
    /// Steps run.
    pub steps: u64,
    /// From the last plan of a step to the next step's first wake-up: the
    /// coordinator's serial part (applying modes, the schedule, the
    /// broadcast), when no agent has anything to do. Realtime: includes
    /// the sleep until the next period.
    pub serial: Duration,
    /// From the first wake-up of a step to its last plan.
    pub collect: Duration,
    /// Times the coordinator blocked while collecting.
    pub waits: u64,
    /// Of `serial`: the rest of the collect loop and applying the modes (eq. 8).
    pub apply: Duration,
    /// Of `serial`: ranks and the wake schedule.
    pub schedule: Duration,
    /// Of `serial`: encoding and publishing the broadcast.
    pub broadcast: Duration,
    /// Of `serial`: waking the agents that wait for no one (a woken agent may
    /// preempt the coordinator here, so this includes agents' work).
    pub wake: Duration,
    /// Agents woken by the coordinator (those that wait for no one).
    pub first_wakes: u64,
    /// `--agent-scheduling fifo`: agent priorities changed (one system
    /// call each, part of `schedule`).
    pub priority_changes: u64,
    /// Summed over the steps, logged only at `info`: the step's critical
    /// path in solve times alone (`Schedule::critical_path`), ...
    pub solve_critical_path: f64,
    /// ... and all its solve times divided by the cores: together the
    /// lower bound `max(W / c, L)` on `collect` if messaging were free.
    pub solve_per_core: f64,
}

impl ClockTimes {
    fn log(&self) {
        let per = |d: Duration| d.as_secs_f64() * 1e6 / self.steps.max(1) as f64;
        tracing::info!(
            steps = self.steps,
            serial_us = per(self.serial),
            collect_us = per(self.collect),
            waits = self.waits as f64 / self.steps.max(1) as f64,
            apply_us = per(self.apply),
            schedule_us = per(self.schedule),
            broadcast_us = per(self.broadcast),
            wake_us = per(self.wake),
            first_wakes = self.first_wakes as f64 / self.steps.max(1) as f64,
            priority_changes = self.priority_changes as f64 / self.steps.max(1) as f64,
            solve_critical_path_us = self.solve_critical_path * 1e6 / self.steps.max(1) as f64,
            solve_per_core_us = self.solve_per_core * 1e6 / self.steps.max(1) as f64,
            "mean time per step"
        );
    }
}

/// Moves the coordinator's thread to `SCHED_FIFO` at `priority` (it is
/// under `SCHED_FIFO` already, so this cannot need more permission than it
/// had); a failure only costs speed and is logged.
fn coordinator_priority(priority: i32) {
    if let Err(e) = swarm_sched::set_own_fifo_priority(priority) {
        tracing::warn!("cannot move the coordinator to SCHED_FIFO priority {priority}: {e}");
    }
}

/// Run the coordinator to the end of the run.
pub fn run(args: &CoordinatorArgs) -> Result<Summary, CoordinatorError> {
    let started = Instant::now();
    let cfg = Config::from_toml_file(&args.config)
        .map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
    cfg.validate()
        .map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
    if cfg.strategy == Strategy::Csmpc {
        return Err(CoordinatorError::Invalid(
            "strategy csmpc is centralised: run it with `swarm sim`".into(),
        ));
    }
    let n = cfg.agents;
    let horizon = if cfg.strategy == Strategy::Dclf {
        1
    } else {
        cfg.horizon
    };
    let _ = swarm_ipc::raise_fd_limit();
    let base = args
        .ipc_base
        .clone()
        .unwrap_or_else(|| swarm_ipc::namespace::FAST_ROOT_BASE.to_string());
    let ns = RunNamespace::with_base(&args.run_id, &base)
        .map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
    // From the start: agents under SCHED_FIFO must not starve the set-up.
    let fifo = args.agent_scheduling == swarm_sched::Scheduling::Fifo;
    if fifo {
        swarm_sched::set_own_fifo_priority(swarm_sched::COORDINATOR_PRIORITY).map_err(|e| {
            CoordinatorError::Invalid(format!(
                "--agent-scheduling fifo: cannot run the coordinator under SCHED_FIFO priority {}: {e} \
                 (needs root, CAP_SYS_NICE or `ulimit -r {}`)",
                swarm_sched::COORDINATOR_PRIORITY,
                swarm_sched::COORDINATOR_PRIORITY
            ))
        })?;
    }
    ns.cleanup();
    let mut ports = CoordinatorPorts::create(&ns, n).map_err(failed)?;
    println!("READY {}", std::process::id());
    let _ = std::io::stdout().flush();
    ports
        .wait_for_agents(Duration::from_secs_f64(args.hello_timeout_s))
        .map_err(failed)?;
    tracing::info!(n, "all agents attached");
    let mut states = initial_states(&cfg);
    let mut previous: Vec<Vec<Mode>> = vec![Vec::new(); n];
    let mut is_failed = vec![false; n];
    let mut misses = vec![0u32; n];
    let clock = cfg.clock;
    // Agents whose death was recorded (until they plan again).
    let mut reported_dead = vec![false; n];
    let mut watch = match clock {
        Clock::Realtime => Some(DeathWatch::start(ns.clone()).map_err(failed)?),
        Clock::Lockstep => None,
    };
    let mut priorities = swarm_sched::Priorities::new(n);
    // Each agent's process, from its plans (`PlanMsg::pid`; 0: none yet).
    let mut agent_pid = vec![0u32; n];
    let mut rec = Recorder::new(&cfg, clock.as_str(), &states, Some(&args.out)).map_err(failed)?;
    let period = Duration::from_secs_f64(cfg.dt);
    let mut t0 = Instant::now();
    let mut buf = Vec::new();
    let ctl = Controller::new(&cfg);
    let mut hellos: Vec<u32> = (0..n).map(|i| ports.hello_count(i)).collect();
    let model = swarm_control_model(&cfg);
    // The agents run on this machine (iceoryx2 is shared memory).
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let mut clock_times = ClockTimes::default();
    let result = (|| -> Result<(), CoordinatorError> {
        // A finished step's record (metrics, trajectory), written while the
        // agents plan the next one instead of on the critical path.
        let mut unrecorded: Option<(u64, Vec<Mode>, Vec<f64>)> = None;
        // When the previous step's last plan was in (see `ClockTimes`).
        let mut collected: Option<Instant> = None;
        for k in 0..cfg.steps() {
            // A termination request must end the run even when no wait is
            // pending (e.g. every agent failed and the clock only sleeps).
            if swarm_ipc::signal::termination_requested().is_some() {
                return Err(CoordinatorError::Terminated);
            }
            let span = tracing::debug_span!("step", step = k);
            let _g = span.enter();
            // Realtime: a clock that fell behind (the machine stalled, a step
            // overran) re-anchors so this step still gets a full period,
            // instead of racing through deadlines already past, where every
            // agent would miss and, three steps on, be declared failed.
            if clock == Clock::Realtime && k > 0 {
                let due = t0 + period * k as u32;
                let now = Instant::now();
                if now > due + period {
                    tracing::warn!(
                        step = k,
                        behind_ms = (now - due).as_secs_f64() * 1e3,
                        "realtime clock fell behind; re-anchored"
                    );
                    t0 = now - period * k as u32;
                }
            }
            // The step's wake schedule (see `swarm_control::schedule`): the
            // agents wake each other along the dependency graph and only the
            // sinks wake the coordinator, so the coordinator is off the chain.
            let t_sched = Instant::now();
            let ranks_k = ctl.ranks(&states);
            let schedule = Schedule::new(
                &ctl,
                &StepView {
                    step: k,
                    states: &states,
                    ranks: &ranks_k,
                    failed: &is_failed,
                    previous: &previous,
                },
                cores,
            );
            if fifo {
                let u = priorities.update(
                    &schedule.height,
                    |i| agent_pid[i],
                    |i, pid| swarm_sched::is_agent_process(pid, &args.run_id, i),
                    &mut swarm_sched::Kernel,
                );
                clock_times.priority_changes += u.changed as u64;
            }
            tracing::debug!(
                levels = schedule.levels,
                serial = schedule.serial.iter().filter(|&&x| x).count(),
                "dependency levels"
            );
            let mut msgs = state_msgs(&states, &previous, &is_failed);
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
            ports.expect_sinks(
                k,
                (0..n)
                    .filter(|&i| schedule.wakes_coordinator[i] && !is_failed[i])
                    .count(),
            );
            ports
                .publish_state(k, horizon as u32, Command::Plan, &msgs)
                .map_err(failed)?;
            let t_wake = Instant::now();
            // (Under fifo the kernel wakes the sleepers of one futex call
            // highest priority first: its waiter queues are priority-sorted.)
            let mut first = schedule.first_level(&is_failed);
            clock_times.first_wakes += first.len() as u64;
            // Failed agents may be alive (slow, or restarted): wake them too, so
            // they can plan this step and rejoin.
            first.extend((0..n).filter(|&i| is_failed[i]));
            // All at once: one system call per 32 agents (the wake board).
            ports.wake_agents(&first).map_err(failed)?;
            let woken = Instant::now();
            if let Some(t) = collected.take() {
                clock_times.serial += woken - t;
                clock_times.apply += t_sched - t;
                clock_times.schedule += t_pub - t_sched;
                clock_times.broadcast += t_wake - t_pub;
                clock_times.wake += woken - t_wake;
            }
            // `states` still holds the previous step's result here.
            if let Some((kp, applied_p, times_p)) = unrecorded.take() {
                rec.record_step(kp, &applied_p, &times_p, None, &states)
                    .map_err(failed)?;
            }
            // Step 0 is always waited for (agents set up their subscriptions
            // then); the realtime clock starts when it is done.
            let step_clock = if k == 0 { Clock::Lockstep } else { clock };
            let deadline = match step_clock {
                Clock::Lockstep => Instant::now() + Duration::from_secs_f64(args.agent_timeout_s),
                Clock::Realtime => t0 + period * (k as u32 + 1),
            };
            // Lockstep under fifo: collect at the agents' lowest priority, so
            // a sink waking the coordinator does not preempt an agent (it
            // drains when a core is free); back on top for the serial part.
            // Realtime keeps the top priority: its deadline must be kept.
            let low_collect = fifo && step_clock == Clock::Lockstep;
            if low_collect {
                coordinator_priority(swarm_sched::AGENT_PRIORITY_MIN);
            }
            let mut plans: Vec<Option<PlanMsg>> = vec![None; n];
            let mut modes_of: Vec<Vec<Mode>> = vec![Vec::new(); n];
            let mut pending = is_failed.iter().filter(|f| !**f).count();
            let mut next_liveness = Instant::now() + LIVENESS_FIRST;
            let mut death = false;
            let mut full_drain = false;
            // Agents whose plan queue was drained this step after they or a
            // member waiting for them woke the coordinator.
            let mut drained = vec![false; n];
            let mut visit: Vec<usize> = Vec::new();
            let mut drain_list: Vec<usize> = Vec::new();
            // Realtime with failed agents: keep draining until the deadline,
            // so an agent that plans again rejoins even if it is the only one.
            let rejoin_window = clock == Clock::Realtime && k > 0 && is_failed.iter().any(|&f| f);
            while pending > 0 || (rejoin_window && Instant::now() < deadline) {
                buf.clear();
                if full_drain {
                    ports.drain_plans(&mut buf).map_err(failed)?;
                    full_drain = false;
                } else {
                    // A sink that woke us has published, so has everyone it
                    // waited for, transitively: drain them all, each once.
                    visit.clear();
                    ports.take_woken(&mut visit);
                    drain_list.clear();
                    while let Some(i) = visit.pop() {
                        if i < n && !drained[i] {
                            drained[i] = true;
                            drain_list.push(i);
                            visit.extend_from_slice(&schedule.deps[i]);
                        }
                    }
                    ports
                        .drain_plans_of(&drain_list, &mut buf)
                        .map_err(failed)?;
                }
                for p in buf.drain(..) {
                    if p.step < k && (p.agent as usize) < n {
                        continue; // a late plan of an earlier step (realtime)
                    }
                    let i = (p.agent as usize).min(n - 1);
                    match check_plan(&p, p.agent as usize, k, horizon, &states[i], &model) {
                        Ok(modes) => {
                            if plans[i].is_none() {
                                if is_failed[i] {
                                    // A slow or restarted agent, not a dead one: it plans again, so it rejoins.
                                    is_failed[i] = false;
                                    reported_dead[i] = false;
                                    misses[i] = 0;
                                    tracing::warn!(
                                        agent = i,
                                        step = k,
                                        "agent rejoined: planning again"
                                    );
                                    rec.add_fault(Fault {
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
                            rec.add_rejected(&format!("agent{}", p.agent));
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
                if pending == 0 && !rejoin_window {
                    break;
                }
                let now = Instant::now();
                if now >= deadline {
                    break;
                }
                if now >= next_liveness {
                    next_liveness = now + LIVENESS_PERIOD;
                    full_drain = true;
                    // Safety net for a slow step: wake everyone (spurious wake-ups are harmless).
                    ports.wake_all().map_err(failed)?;
                    for d in ns.dead_agents() {
                        if d < n && !is_failed[d] && plans[d].is_none() {
                            is_failed[d] = true;
                            pending -= 1;
                            death = true;
                            record_death(&mut rec, d, k);
                        }
                    }
                    if death {
                        // Agents blocked on the dead one cannot finish this step: move on.
                        ns.cleanup();
                        break;
                    }
                    continue;
                }
                let until = deadline.min(next_liveness);
                clock_times.waits += 1;
                match ports.wait_woken(until.saturating_duration_since(Instant::now())) {
                    Ok(swarm_ipc::Wake::TimedOut) => full_drain = true,
                    Ok(_) => {}
                    Err(e) if e.is_termination() => return Err(CoordinatorError::Terminated),
                    Err(e) => return Err(failed(e)),
                }
            }
            if low_collect {
                coordinator_priority(swarm_sched::COORDINATOR_PRIORITY);
            }
            let now = Instant::now();
            clock_times.collect += now - woken;
            for (pid, p) in agent_pid.iter_mut().zip(&plans) {
                if let Some(p) = p {
                    *pid = p.pid;
                }
            }
            if tracing::enabled!(tracing::Level::INFO) {
                let solve = |i: usize| plans[i].as_ref().map_or(0.0, |p| p.solve_time_s);
                clock_times.solve_critical_path += schedule.critical_path(&is_failed, solve);
                clock_times.solve_per_core += (0..n).map(solve).sum::<f64>() / cores as f64;
            }
            clock_times.steps += 1;
            collected = Some(now);
            // Realtime: an agent failed for missed deadlines may have died;
            // the node scan that tells runs beside the clock (see
            // `death_watch`) and its answer is used at the deadline it is
            // ready by.
            if let Some(watch) = watch.as_mut() {
                for d in watch.poll().unwrap_or_default() {
                    if d >= n || reported_dead[d] || plans[d].is_some() {
                        continue;
                    }
                    reported_dead[d] = true;
                    is_failed[d] = true;
                    record_death(&mut rec, d, k);
                }
            }
            // A new process for an agent (its hello count went up): it was restarted.
            for (i, seen) in hellos.iter_mut().enumerate() {
                let now = ports.hello_count(i);
                if now > *seen {
                    *seen = now;
                    tracing::warn!(
                        agent = i,
                        step = k,
                        "agent restarted: a new process said hello"
                    );
                    rec.add_fault(Fault {
                        agent: i,
                        step: k,
                        cause: "restarted: a new process said hello".into(),
                    });
                }
            }
            // Who is still missing, and which of them are the cause (not blocked on someone else).
            let missing: Vec<usize> = (0..n)
                .filter(|&i| !is_failed[i] && plans[i].is_none())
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
                if is_failed[i] {
                    previous[i] = Vec::new();
                    continue;
                }
                match &plans[i] {
                    Some(p) => {
                        applied[i] = modes_of[i][0];
                        times[i] = p.solve_time_s;
                        if p.status != 0 {
                            rec.add_infeasible(1);
                        }
                        previous[i] = std::mem::take(&mut modes_of[i]);
                        misses[i] = 0;
                    }
                    None => {
                        missed += 1;
                        misses[i] += 1;
                        tracing::debug!(agent = i, step = k, "no plan by the deadline");
                        applied[i] = previous[i].get(1).copied().unwrap_or(Mode::HOLD);
                        let mut shifted: Vec<Mode> = previous[i].iter().skip(1).copied().collect();
                        if !shifted.is_empty() {
                            shifted.push(Mode::HOLD);
                        }
                        previous[i] = shifted;
                        let fail = match clock {
                            Clock::Lockstep => root_cause[i],
                            Clock::Realtime => misses[i] >= args.max_misses,
                        };
                        if fail {
                            is_failed[i] = true;
                            previous[i] = Vec::new();
                            applied[i] = Mode::HOLD;
                            let cause = match clock {
                                Clock::Lockstep => {
                                    format!("no plan within {} s", args.agent_timeout_s)
                                }
                                Clock::Realtime => {
                                    format!("{} consecutive deadline misses", misses[i])
                                }
                            };
                            tracing::error!(agent = i, step = k, "agent failed: {cause}");
                            rec.add_fault(Fault {
                                agent: i,
                                step: k,
                                cause,
                            });
                            // Was it a death? (Asked beside the clock.)
                            if let Some(watch) = watch.as_mut() {
                                watch.request();
                            }
                        } else if clock == Clock::Lockstep {
                            tracing::warn!(agent = i, step = k, "no plan (blocked on a failed member): previous plan's next mode applied");
                        }
                    }
                }
            }
            if clock == Clock::Realtime {
                rec.add_deadline_misses(missed);
            }
            for (i, x) in states.iter_mut().enumerate() {
                *x = step(x, applied[i], &model);
            }
            unrecorded = Some((k, applied, times));
            if k == 0 {
                // The realtime clock starts now: step 1 is due one period from here.
                t0 = Instant::now() - period;
            }
            if clock == Clock::Realtime {
                let next = t0 + period * (k as u32 + 1);
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                }
            }
        }
        if let Some((kp, applied_p, times_p)) = unrecorded.take() {
            rec.record_step(kp, &applied_p, &times_p, None, &states)
                .map_err(failed)?;
        }
        Ok(())
    })();
    if fifo {
        // The stop must not wait behind the agents (a collect may have ended early).
        coordinator_priority(swarm_sched::COORDINATOR_PRIORITY);
    }
    let _ = ports.publish_state(
        cfg.steps(),
        horizon as u32,
        Command::Stop,
        &state_msgs(&states, &previous, &is_failed),
    );
    let _ = ports.wake_all();
    clock_times.log();
    if let Err(e) = result {
        rec.abandon();
        return Err(e);
    }
    let summary = rec
        .finish(started.elapsed().as_secs_f64(), &states)
        .map_err(failed)?;
    Ok(summary)
}

fn swarm_control_model(cfg: &Config) -> swarm_model::ModelParams {
    swarm_model::ModelParams {
        dt: cfg.dt,
        vbar: cfg.vbar,
        wbar: cfg.wbar,
        phi_max: cfg.phi_max,
        theta_max: cfg.theta_max,
        psi_max: cfg.psi_max,
    }
}

/// Entry point of the `swarm-coordinator` binary.
pub fn main_entry() -> std::process::ExitCode {
    let args = CoordinatorArgs::parse();
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(&args.log_level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colour only on a terminal: `--log-dir` files stay plain text.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
    match run(&args) {
        Ok(s) => {
            println!("DONE steps={} wall_time_s={:.3}", s.steps, s.wall_time_s);
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: coordinator: {e}");
            std::process::ExitCode::from(match e {
                CoordinatorError::Invalid(_) => 2,
                _ => 1,
            })
        }
    }
}
