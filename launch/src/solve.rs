//! `swarm solve FILE`: re-solve a dumped local problem offline.

use crate::common::CliError;
use clap::Args;
use std::path::PathBuf;
use std::time::Instant;
use swarm_control::{solve_exhaustive, solve_fast, PlanRecord, ProblemDump, DUMP_FORMAT};

/// Flags of `swarm solve`.
#[derive(Args, Debug)]
pub struct SolveArgs {
    /// A problem dump written by --dump-agent/--dump-step.
    pub file: PathBuf,
    /// Local solver implementation.
    #[arg(long, default_value = "fast", value_parser = clap::builder::PossibleValuesParser::new(
        swarm_config::SolverKind::ALL.iter().map(|v| v.as_str())
    ))]
    pub solver: String,
}

/// Run `swarm solve`: prints `{ "plan": ..., "applied": ..., "matches_applied": ..., "solve_time_s": ... }`.
pub fn run(args: &SolveArgs) -> Result<(), CliError> {
    let kind: swarm_config::SolverKind = args.solver.parse()?;
    let text = std::fs::read_to_string(&args.file)
        .map_err(|e| CliError::Invalid(format!("cannot read {}: {e}", args.file.display())))?;
    let dump: ProblemDump = serde_json::from_str(&text).map_err(|e| {
        CliError::Invalid(format!(
            "{} is not a problem dump: {e}",
            args.file.display()
        ))
    })?;
    if dump.format != DUMP_FORMAT {
        return Err(CliError::Invalid(format!(
            "{}: format {:?}, expected {DUMP_FORMAT:?}",
            args.file.display(),
            dump.format
        )));
    }
    dump.problem
        .validate()
        .map_err(|e| CliError::Invalid(format!("{}: {e}", args.file.display())))?;
    let t0 = Instant::now();
    let plan = match kind {
        swarm_config::SolverKind::Fast => solve_fast(&dump.problem),
        swarm_config::SolverKind::Exhaustive => solve_exhaustive(&dump.problem),
    };
    let dt = t0.elapsed().as_secs_f64();
    let rec = PlanRecord::from(&plan);
    let matches = dump
        .applied
        .as_ref()
        .map(|a| a.modes == rec.modes && a.cost == rec.cost);
    let out = serde_json::json!({
        "agent": dump.problem.agent,
        "step": dump.problem.step,
        "solver": kind.as_str(),
        "plan": rec,
        "solve_time_s": dt,
        "applied": dump.applied,
        "matches_applied": matches,
    });
    println!("{}", serde_json::to_string_pretty(&out).unwrap_or_default());
    Ok(())
}
