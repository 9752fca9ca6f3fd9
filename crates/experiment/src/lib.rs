//! The paper's studies as resumable batches of single-process runs.
//!
//! | module | study | default output |
//! |---|---|---|
//! | [`table2`] | §V Table II and Figs. 3-6: dSMPC, cSMPC, dCLF, n = 20, 25 seeds, 100 s | `results/table2` |
//! | [`scaling`] | Fig. 7: dSMPC solve times for n = 10, 20, ..., 150 | `results/scaling` |
//! | [`ablation`] | what the options the paper leaves open do (SPEC §3, Remark 4.1) | `results/ablation` |
//! | [`packing`] | which far-field rule packs the swarm at every size (the default's evidence) | `results/packing` |
//! | [`robustness`] | disturbances, measurement noise, late and lost plans, obstacles (`docs/robustness.md`) | `results/robustness` |
//!
//! Every study is a list of runs, each a run directory `DIR/runs/NAME/`
//! written by [`swarm_sim::run`] (atomically: `NAME.partial` is renamed to
//! `NAME` only when the run completed). The runs execute on `--jobs` worker
//! threads; a run whose `summary.json` exists is skipped, so an interrupted
//! study (Ctrl-C) resumes where it stopped when the same command is run
//! again, and gives the same tables (every run is deterministic given its
//! configuration; only measured times differ). A finished run whose
//! configuration differs from the one the command asks for is refused
//! rather than mixed in.
//!
//! Every `run` function checks all its flags and builds and validates every
//! run's configuration before it writes anything; a bad flag is an
//! [`ExperimentError::Invalid`] naming the value.

pub mod ablation;
pub mod figures;
pub mod packing;
mod report;
pub mod robustness;
pub mod runner;
pub mod scaling;
pub mod table2;
mod util;

pub use runner::Control;
pub use util::MEASURED_COLUMNS;

use std::fmt;

/// Why a study did not complete.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ExperimentError {
    /// Invalid input (a flag, a `--set` value, an output directory that
    /// holds something else). Nothing was written. Exit status 2.
    Invalid(String),
    /// A runtime failure or an interruption (the message says which; finished
    /// runs are kept and a re-run resumes). Exit status 1.
    Failed(String),
}

impl swarm_config::HasExitKind for ExperimentError {
    /// 2 for invalid input, 1 otherwise (SPEC §6).
    fn exit_kind(&self) -> swarm_config::ExitKind {
        match self {
            ExperimentError::Invalid(_) => swarm_config::ExitKind::Invalid,
            ExperimentError::Failed(_) => swarm_config::ExitKind::Failed,
        }
    }
}

impl fmt::Display for ExperimentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExperimentError::Invalid(m) => write!(f, "invalid input: {m}"),
            ExperimentError::Failed(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for ExperimentError {}
