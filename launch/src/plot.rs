//! `swarm plot DIR`: figures for a run directory or a Table II directory.

use crate::common::CliError;
use clap::Args;
use std::path::PathBuf;
use swarm_config::Strategy;

/// Flags of `swarm plot`.
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// A run directory (with summary.json) or an experiment directory (with runs/).
    pub dir: PathBuf,
}

/// Run `swarm plot`.
pub fn run(args: &PlotArgs) -> Result<(), CliError> {
    let dir = &args.dir;
    if dir.join("summary.json").is_file() {
        let files = swarm_plot::plot_run(dir).map_err(|e| CliError::Failed(e.to_string()))?;
        for f in files {
            println!("{}", f.display());
        }
        return Ok(());
    }
    if dir.join("table2_runs.csv").is_file() {
        let mut groups: Vec<(Strategy, Vec<PathBuf>, Vec<swarm_output::Summary>)> = Vec::new();
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir.join("runs"))
            .map_err(|e| CliError::Invalid(format!("{}: {e}", dir.join("runs").display())))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.join("summary.json").is_file())
            .collect();
        entries.sort();
        for p in entries {
            let s = swarm_output::read_summary(&p.join("summary.json"))
                .map_err(|e| CliError::Failed(e.to_string()))?;
            let strat: Strategy = s.strategy.parse()?;
            match groups.iter_mut().find(|g| g.0 == strat) {
                Some(g) => {
                    g.1.push(p);
                    g.2.push(s);
                }
                None => groups.push((strat, vec![p], vec![s])),
            }
        }
        let view: Vec<(Strategy, Vec<PathBuf>, Vec<&swarm_output::Summary>)> = groups
            .iter()
            .map(|(s, d, v)| (*s, d.clone(), v.iter().collect()))
            .collect();
        let (lines, err) = swarm_experiment::figures::table2_figures(dir, &view);
        for l in lines.iter().filter(|l| l.starts_with("- ")) {
            println!("{l}");
        }
        return match err {
            Some(e) => Err(CliError::Failed(e)),
            None => Ok(()),
        };
    }
    if dir.join("runs").is_dir() {
        return Err(CliError::Invalid(format!(
            "{}: for a scaling or ablation directory, re-run its `swarm experiment` command with --out {} (finished runs are reused) to redraw its figures",
            dir.display(),
            dir.display()
        )));
    }
    Err(CliError::Invalid(format!(
        "{}: not a run directory (no summary.json) nor an experiment directory (no runs/)",
        dir.display()
    )))
}
