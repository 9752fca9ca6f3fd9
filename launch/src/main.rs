//! `swarm`: the command-line front of the project (SPEC §6).
//!
//! * `swarm run` — the multi-process swarm (coordinator + n agent processes);
//! * `swarm sim` — the single-process reference simulation (all strategies);
//! * `swarm experiment table2|scaling|ablation` — the paper's studies;
//! * `swarm plot DIR` — figures of a run or experiment directory;
//! * `swarm view DIR` — the replay page and animation of a run (or experiment);
//! * `swarm solve FILE` — re-solve a dumped local problem offline;
//! * `swarm bench lockstep|realtime` — multi-process speed as ratios;
//! * `swarm clean` — remove what killed runs left behind.
//!
//! Exit status: 0 on success, 2 on invalid input (nothing written), 1 on a
//! runtime failure.

mod bench;
mod clean;
mod common;
mod experiment;
mod figures;
mod plot;
mod report;
mod run;
mod scratch;
mod sim;
mod solve;
mod view;

use clap::{Parser, Subcommand};
use std::process::ExitCode;
use swarm_config::HasExitKind;

#[derive(Parser, Debug)]
#[command(
    name = "swarm",
    version,
    about = "Distributed switching MPC for quadrotor swarm aggregation"
)]
struct Cli {
    /// Log level for stderr (error, warn, info, debug, trace); RUST_LOG overrides.
    #[arg(long, global = true, default_value = "warn")]
    log_level: String,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the multi-process swarm: a coordinator and one process per UAV over iceoryx2.
    Run(run::RunArgs),
    /// Run the single-process reference simulation.
    Sim(sim::SimArgs),
    /// The paper's studies: Table II, scaling (Fig. 7), and an ablation of the open options.
    Experiment(experiment::ExperimentArgs),
    /// Draw the figures of a run or an experiment directory.
    Plot(plot::PlotArgs),
    /// Write a run's interactive replay page (replay.html) and animation (trajectories.gif).
    View(view::ViewArgs),
    /// Re-solve a dumped local problem and print the plan as JSON.
    Solve(solve::SolveArgs),
    /// Measure the multi-process system against the single-process simulator.
    Bench(bench::BenchArgs),
    /// Remove what killed runs left behind (private directories, shared memory).
    Clean(clean::CleanArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    common::init_logging(&cli.log_level);
    let result = match &cli.command {
        Command::Run(a) => run::run(a),
        Command::Sim(a) => sim::run(a),
        Command::Experiment(a) => experiment::run(a),
        Command::Plot(a) => plot::run(a),
        Command::View(a) => view::run(a),
        Command::Solve(a) => solve::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Clean(a) => clean::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
