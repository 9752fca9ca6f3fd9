//! `swarm experiment table2 | scaling | ablation` (crate swarm-experiment).

use crate::common::CliError;
use clap::{Args, Subcommand};
use swarm_experiment::{Control, ExperimentError};

/// Flags of `swarm experiment`.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub which: Study,
}

/// Which study.
#[derive(Subcommand, Debug)]
pub enum Study {
    /// The paper's Table II and Figs. 3-6: n = 20, 25 seeds, 100 s, dSMPC / cSMPC / dCLF.
    Table2(swarm_experiment::table2::Table2Args),
    /// The paper's Fig. 7: dSMPC solve times for n = 10..150.
    Scaling(swarm_experiment::scaling::ScalingArgs),
    /// What the options the paper leaves open do (SPEC §3, Remark 4.1).
    Ablation(swarm_experiment::ablation::AblationArgs),
    /// Which far-field rule packs the swarm at every size: μδ against n per rule.
    Packing(swarm_experiment::packing::PackingArgs),
    /// Where dSMPC holds and breaks: disturbances, noise, late and lost plans, obstacles.
    Robustness(swarm_experiment::robustness::RobustnessArgs),
}

fn map(e: ExperimentError) -> CliError {
    match e {
        ExperimentError::Invalid(m) => CliError::Invalid(m),
        ExperimentError::Failed(m) => CliError::Failed(m),
    }
}

/// Run `swarm experiment`.
pub fn run(args: &ExperimentArgs) -> Result<(), CliError> {
    let ctl = Control::interactive();
    match &args.which {
        Study::Table2(a) => swarm_experiment::table2::run(a, &ctl),
        Study::Scaling(a) => swarm_experiment::scaling::run(a, &ctl),
        Study::Ablation(a) => swarm_experiment::ablation::run(a, &ctl),
        Study::Packing(a) => swarm_experiment::packing::run(a, &ctl),
        Study::Robustness(a) => swarm_experiment::robustness::run(a, &ctl),
    }
    .map_err(map)
}
