//! `swarm-coordinator`: the truth state, the sampling clock and the metrics
//! of a multi-process run (SPEC §5).
//!
//! The coordinator is a state machine over its transport
//! ([`machine::Coordinator`], generic over
//! [`swarm_ipc::CoordinatorTransport`]): **new** (configuration, `x_0`),
//! **start** (every agent's hello), **step** (broadcast, record the step
//! before, collect plans until the clock says so, apply eq. 8), **stop**
//! (the last record, the stop broadcast, the run directory). The deadline,
//! failure, rejoin and rogue-plan rules live in it, whichever transport
//! carries the messages, and are unit-tested over the in-memory transport
//! (`coordinator/tests/machine.rs`). This file is the binary around it: the
//! command line, the transport (`--transport iceoryx2|zenoh`), the
//! `READY <pid>` line the launcher waits for.
//!
//! Transports. `iceoryx2` (the default): the coordinator **creates** and
//! sizes every service of the run's namespace for n before any agent
//! starts, and wakes the agents through the run's wake board. `zenoh`: it
//! opens a Zenoh session (peer by default, listening on `--zenoh-listen`),
//! declares the run's key expressions and its liveliness token, and
//! refuses to start if another coordinator of the same run id is alive
//! (`swarm_zenoh`).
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
pub mod machine;

use clap::Parser;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use swarm_config::{Config, Strategy};
use swarm_ipc::{
    CoordinatorPorts, CoordinatorTransport, RunNamespace, TransportArgs, TransportKind,
};
use swarm_output::Summary;

pub use machine::{rejected_key, Coordinator, Rules, StepReport, MAX_PROBE_GAP, PROBE_WAIT};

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
    /// Seconds to wait for every agent's hello (0.1 to 86400).
    #[arg(long, default_value_t = 60.0, value_parser = parse_timeout_s)]
    pub hello_timeout_s: f64,
    /// Lockstep: seconds without a plan before an agent is declared failed
    /// (0.1 to 86400).
    #[arg(long, default_value_t = 5.0, value_parser = parse_timeout_s)]
    pub agent_timeout_s: f64,
    /// Realtime: consecutive deadline misses that declare an agent failed.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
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
    /// The transport and, for Zenoh, the session (`--zenoh-mode` default:
    /// peer).
    #[command(flatten)]
    pub transport: TransportArgs,
}

/// Shortest timeout accepted (`--agent-timeout-s`, `--hello-timeout-s`):
/// below it a loaded machine fails every agent at its first step.
pub const MIN_TIMEOUT_S: f64 = 0.1;
/// Longest timeout accepted: one day.
pub const MAX_TIMEOUT_S: f64 = 86_400.0;

/// Parses a timeout in seconds: a finite number in
/// [`MIN_TIMEOUT_S`]`..=`[`MAX_TIMEOUT_S`] (NaN, infinities, 0, negative
/// and absurd values are refused: they once panicked the coordinator,
/// failed in its parser, or failed every agent at once).
pub fn parse_timeout_s(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{:?} is not a number of seconds", swarm_config::shorten(s)))?;
    if !(v.is_finite() && (MIN_TIMEOUT_S..=MAX_TIMEOUT_S).contains(&v)) {
        return Err(format!(
            "{} s is outside {MIN_TIMEOUT_S}..={MAX_TIMEOUT_S} s",
            swarm_config::Num(v)
        ));
    }
    Ok(v)
}

/// Why a coordinator did not complete its run (a transport or file-system
/// failure: `Failed`).
pub type CoordinatorError = swarm_config::ProcessError;

pub(crate) fn failed(e: impl std::fmt::Display) -> CoordinatorError {
    CoordinatorError::Failed(e.to_string())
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
    pub(crate) fn log(&self) {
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

/// Run the coordinator to the end of the run.
pub fn run(args: &CoordinatorArgs) -> Result<Summary, CoordinatorError> {
    let started = Instant::now();
    swarm_ipc::quiet_iceoryx2_log();
    // Read only if no other user could have written or replaced it.
    let cfg =
        swarm_ipc::private_file::read_config(&args.config).map_err(CoordinatorError::Invalid)?;
    swarm_sim::validate(&cfg).map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
    if cfg.strategy == Strategy::Csmpc {
        return Err(CoordinatorError::Invalid(
            "strategy csmpc is centralised: run it with `swarm sim`".into(),
        ));
    }
    args.transport.check().map_err(CoordinatorError::Invalid)?;
    let n = cfg.agents;
    let fifo = args.agent_scheduling == swarm_sched::Scheduling::Fifo;
    let rules = Rules {
        agent_timeout: Duration::from_secs_f64(args.agent_timeout_s),
        max_misses: args.max_misses,
        fifo,
        run_id: args.run_id.clone(),
    };
    // Validated before anything is created.
    let ns = RunNamespace::of_process(&args.run_id, args.ipc_base.as_deref())
        .map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
    // Under the fair policies: the short slice, so that the clock's
    // wake-ups get a busy core back soon (threads started later inherit it).
    if !fifo {
        swarm_sched::use_short_slice();
    }
    // From the start: agents under SCHED_FIFO must not starve the set-up.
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
    match args.transport.transport {
        TransportKind::Iceoryx2 => {
            let _ = swarm_ipc::raise_fd_limit();
            ns.cleanup();
            let ports = CoordinatorPorts::create(&ns, n).map_err(failed)?;
            drive(&cfg, rules, ports, args, started)
        }
        TransportKind::Zenoh => run_zenoh(&cfg, rules, args, started),
    }
}

#[cfg(feature = "zenoh")]
fn run_zenoh(
    cfg: &Config,
    rules: Rules,
    args: &CoordinatorArgs,
    started: Instant,
) -> Result<Summary, CoordinatorError> {
    let settings = swarm_zenoh::Settings::from_args(&args.transport, swarm_ipc::ZenohMode::Peer)
        .map_err(|e| CoordinatorError::Invalid(e.to_string()))?;
    let t =
        swarm_zenoh::ZenohCoordinator::open(&args.run_id, cfg.agents, &settings).map_err(|e| {
            match e.is_invalid_input() {
                true => CoordinatorError::Invalid(e.to_string()),
                false => CoordinatorError::Failed(e.to_string()),
            }
        })?;
    drive(cfg, rules, t, args, started)
}

#[cfg(not(feature = "zenoh"))]
fn run_zenoh(
    _cfg: &Config,
    _rules: Rules,
    _args: &CoordinatorArgs,
    _started: Instant,
) -> Result<Summary, CoordinatorError> {
    Err(CoordinatorError::Invalid(
        "invalid --transport zenoh: this build has no Zenoh transport (built without the `zenoh` feature)"
            .into(),
    ))
}

/// The lifecycle of [`Coordinator`] over transport `t`: `READY`, start,
/// every step, stop.
fn drive<T: CoordinatorTransport>(
    cfg: &Config,
    rules: Rules,
    t: T,
    args: &CoordinatorArgs,
    started: Instant,
) -> Result<Summary, CoordinatorError> {
    let mut c = Coordinator::new(cfg, rules, t)?;
    println!("READY {}", std::process::id());
    let _ = std::io::stdout().flush();
    let outcome = c
        .start(
            Duration::from_secs_f64(args.hello_timeout_s),
            Some(&args.out),
        )
        .and_then(|()| c.run_to_end());
    c.stop(outcome, started)
}

/// Entry point of the `swarm-coordinator` binary.
pub fn main_entry() -> std::process::ExitCode {
    let args = CoordinatorArgs::parse();
    swarm_ipc::init_logging(&args.log_level, true);
    match run(&args) {
        Ok(s) => {
            println!("DONE steps={} wall_time_s={:.3}", s.steps, s.wall_time_s);
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: coordinator: {e}");
            std::process::ExitCode::from(swarm_config::HasExitKind::exit_code(&e))
        }
    }
}
