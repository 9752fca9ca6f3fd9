//! `swarm clean`: remove what killed runs left behind.
//!
//! A run whose launcher was SIGKILLed leaves its private directory and
//! its iceoryx2 namespace (`/dev/shm/swarm-iox2/<hash>/`, `/dev/shm/<prefix>*`);
//! one whose shared memory an observer still held at its end leaves them
//! until that observer is gone. `swarm clean` removes both for every run
//! of this user whose launcher is no longer running and to whose namespace
//! no process is attached ([`crate::scratch::sweep`]); live runs are never
//! touched. Every `swarm run` does the same at its start.

use crate::common::CliError;
use clap::Args;

/// Flags of `swarm clean`.
#[derive(Args, Debug)]
pub struct CleanArgs {
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Run `swarm clean`: prints what it removed and what it kept (and why).
pub fn run(args: &CleanArgs) -> Result<(), CliError> {
    swarm_ipc::quiet_iceoryx2_log();
    let report = crate::scratch::sweep(&crate::scratch::sweep_bases());
    if !args.quiet {
        for (dir, id) in &report.removed {
            println!("removed run {id}: {} and its shared memory", dir.display());
        }
        for (dir, why) in &report.kept {
            println!("kept {}: {why}", dir.display());
        }
        if report.removed.is_empty() && report.kept.is_empty() {
            println!("nothing to clean");
        }
    }
    Ok(())
}
