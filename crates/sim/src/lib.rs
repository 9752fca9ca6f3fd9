//! `swarm sim`: the single-process reference simulation, and the recording
//! of a run shared with the multi-process coordinator.
//!
//! Each step k: every agent's local problem is built from the measured state
//! `x_k` (the true state, plus measurement noise if configured:
//! [`perturb`]) and the plans already published this step, solved in the order of
//! Fig. 2, and the first mode of every plan is applied with eq. 8. cSMPC
//! replaces the loop by one central solve (eq. 10). The recorder computes the
//! metrics of SPEC §4 on every state `x_0 .. x_K`.

pub mod engine;
pub mod init;
pub mod obstacles;
pub mod perturb;
pub mod recorder;

pub use engine::{hold_plan, Simulation, StepOutcome};
pub use init::initial_states;
pub use obstacles::{obstacles_at, validate};
pub use perturb::Truth;
pub use recorder::{state_metrics, Recorder, StateMetrics};

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use swarm_config::Config;
use swarm_control::{PlanRecord, ProblemDump, DUMP_FORMAT};
use swarm_output::{RunDirError, Summary};

/// Which local problem to dump during a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DumpRequest {
    /// Agent index.
    pub agent: usize,
    /// Step.
    pub step: u64,
}

/// Options of [`run`].
#[derive(Default)]
pub struct SimOptions<'a> {
    /// Run directory to write (None: keep only the summary; the trajectory
    /// is streamed to the run directory, never held in memory).
    pub out: Option<PathBuf>,
    /// Dump one local problem into the run directory.
    pub dump: Option<DumpRequest>,
    /// Called after every step with (steps done, total).
    pub progress: Option<&'a dyn Fn(u64, u64)>,
    /// Set to stop early (Ctrl-C): the run is then abandoned.
    pub stop: Option<&'a AtomicBool>,
}

/// Why a simulation did not complete.
#[derive(Debug)]
pub enum SimError {
    /// The run directory could not be written.
    Output(RunDirError),
    /// The central solver refused its input.
    Central(swarm_csmpc::CentralError),
    /// Stopped before the end (nothing is left behind).
    Interrupted { step: u64 },
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SimError::Output(e) => write!(f, "cannot write the run directory: {e}"),
            SimError::Central(e) => write!(f, "central solver: {e:?}"),
            SimError::Interrupted { step } => {
                write!(f, "interrupted at step {step}; no output kept")
            }
        }
    }
}

impl std::error::Error for SimError {}

/// File name of a problem dump.
pub fn dump_file_name(agent: usize, step: u64) -> String {
    format!("problem-agent{agent}-step{step}.json")
}

/// Run a validated configuration to the end. The trajectory goes to the
/// run directory (`opts.out`) as the run goes; without one only the summary
/// is kept.
pub fn run(cfg: &Config, opts: &SimOptions) -> Result<Summary, SimError> {
    let started = Instant::now();
    let mut sim = Simulation::new(cfg);
    let mut rec = Recorder::new(cfg, "single-process", sim.states(), opts.out.as_deref())
        .map_err(SimError::Output)?;
    let total = cfg.steps();
    for k in 0..total {
        if opts.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            rec.abandon();
            return Err(SimError::Interrupted { step: k });
        }
        let mut dump_err = None;
        let dir = rec.partial_dir().map(|p| p.to_path_buf());
        let outcome = sim.plan(&mut |pb, plan| {
            if let (Some(d), Some(dir)) = (opts.dump, &dir) {
                if d.agent == pb.agent && d.step == pb.step {
                    let dump = ProblemDump {
                        format: DUMP_FORMAT.into(),
                        note: format!(
                            "agent {} at step {} of seed {} ({} agents, swarm sim)",
                            pb.agent, pb.step, cfg.seed, cfg.agents
                        ),
                        problem: pb.clone(),
                        applied: Some(PlanRecord::from(plan)),
                    };
                    let text = serde_json::to_string_pretty(&dump).unwrap_or_default();
                    if let Err(e) =
                        std::fs::write(dir.join(dump_file_name(pb.agent, pb.step)), text)
                    {
                        dump_err = Some(e);
                    }
                }
            }
        });
        let outcome = match outcome {
            Ok(o) => o,
            Err(e) => {
                rec.abandon();
                return Err(SimError::Central(e));
            }
        };
        if let Some(e) = dump_err {
            rec.abandon();
            return Err(SimError::Output(RunDirError::Io(
                dir.unwrap_or_default(),
                e,
            )));
        }
        let applied = sim.apply(&outcome);
        rec.add_infeasible(outcome.infeasible);
        if let Err(e) = rec.record_step(
            k,
            &applied,
            &outcome.solve_times,
            outcome.central_time,
            sim.states(),
        ) {
            rec.abandon();
            return Err(SimError::Output(RunDirError::Io(
                PathBuf::from("metrics.csv"),
                e,
            )));
        }
        if let Some(p) = opts.progress {
            p(k + 1, total);
        }
    }
    let final_states = sim.states().to_vec();
    rec.finish(started.elapsed().as_secs_f64(), &final_states)
        .map_err(SimError::Output)
}
