//! Stand-alone driver of the studies until `swarm experiment ...` is wired:
//! `swarm-experiment table2|scaling|ablation [FLAGS]`.
//! Exit status: 0 done, 2 invalid input (nothing written), 1 failure or interruption.

use clap::{Parser, Subcommand};
use swarm_experiment::{ablation, scaling, table2, Control};

#[derive(Parser)]
#[command(
    name = "swarm-experiment",
    about = "The paper's studies as resumable batches of runs"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Table II and Figs. 3-6: dSMPC, cSMPC, dCLF over 25 seeds.
    Table2(table2::Table2Args),
    /// Fig. 7: dSMPC solve time against swarm size.
    Scaling(scaling::ScalingArgs),
    /// The options the paper leaves open (SPEC §3).
    Ablation(ablation::AblationArgs),
}

fn main() {
    let cli = Cli::parse();
    let ctl = Control::interactive();
    let r = match &cli.cmd {
        Cmd::Table2(a) => table2::run(a, &ctl),
        Cmd::Scaling(a) => scaling::run(a, &ctl),
        Cmd::Ablation(a) => ablation::run(a, &ctl),
    };
    if let Err(e) = r {
        eprintln!("swarm-experiment: {e}");
        std::process::exit(e.exit_code());
    }
}
