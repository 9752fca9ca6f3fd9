//! `swarm sim`: the single-process reference simulation.

use crate::common::{default_out, CliError, DumpFlags, FinishFlags, RunFlags};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use swarm_sim::{SimError, SimOptions};

/// Flags of `swarm sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunFlags,
    /// Run directory to write (default runs/sim-STRATEGY-nN-seedS).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub dump: DumpFlags,
    #[command(flatten)]
    pub finish: FinishFlags,
    /// Print the resolved configuration (TOML, readable by `--config`) and
    /// exit without running.
    #[arg(long)]
    pub print_config: bool,
}

/// Run `swarm sim`.
pub fn run(args: &SimArgs) -> Result<(), CliError> {
    let cfg = args.run.resolve_for(&[(
        "clock",
        "`swarm sim` does not use `clock` (it is single-process, one step after another; the clock is `swarm run --clock`)",
    )])?;
    if args.print_config {
        crate::common::print_config(&cfg);
        return Ok(());
    }
    let out = args.out.clone().unwrap_or_else(|| default_out("sim", &cfg));
    swarm_output::check_target(&out).map_err(|e| CliError::Invalid(e.to_string()))?;
    let dump = args.dump.request(&cfg)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    let bar = if args.finish.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(cfg.steps())
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} steps, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(format!("sim {} n={}", cfg.strategy, cfg.agents));
    let progress = |k: u64, _total: u64| {
        if k.is_multiple_of(50) {
            bar.set_position(k);
        }
    };
    let opts = SimOptions {
        out: Some(out.clone()),
        dump,
        progress: Some(&progress),
        stop: Some(&stop),
    };
    let result = swarm_sim::run(&cfg, &opts);
    bar.finish_and_clear();
    let summary = result.map_err(|e| match e {
        SimError::Interrupted { .. } => CliError::Failed(e.to_string()),
        other => CliError::Failed(other.to_string()),
    })?;
    args.finish.finish(&summary, &out);
    Ok(())
}
