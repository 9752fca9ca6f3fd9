//! `swarm view DIR`: the replay page (`replay.html`) and the animation
//! (`trajectories.gif`) of a run directory, or the replay page of an
//! experiment directory with a picker of its runs (crate `swarm-view`).
//!
//! Exit status: 0 with the files written; 2 on bad input (no such
//! directory, an empty or foreign directory, a run without
//! `trajectory.bin`, an undecodable or inconsistent `trajectory.bin`,
//! `summary.json` or `metrics.csv`, `--frames` below 2), nothing written;
//! 1 when the file system refuses to write (nothing half-written is left:
//! files are written under a temporary name and renamed into place).

use crate::common::CliError;
use clap::Args;
use std::path::PathBuf;

/// Flags of `swarm view`.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A run directory (with summary.json and trajectory.bin) or an experiment directory (with runs/).
    pub dir: PathBuf,
    /// Frames kept per run (evenly spaced states, the first and the last included).
    #[arg(long, default_value_t = swarm_view::DEFAULT_FRAMES)]
    pub frames: usize,
    /// Do not write trajectories.gif.
    #[arg(long)]
    pub no_gif: bool,
}

/// Run `swarm view`.
pub fn run(args: &ViewArgs) -> Result<(), CliError> {
    let opts = swarm_view::ViewOptions {
        frames: args.frames,
        gif: !args.no_gif,
    };
    match swarm_view::write_view(&args.dir, &opts) {
        Ok(files) => {
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Err(e) if e.is_bad_input() => Err(CliError::Invalid(e.to_string())),
        Err(e) => Err(CliError::Failed(e.to_string())),
    }
}
