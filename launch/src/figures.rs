//! Drawing a run's figures with swarm-plot.

use std::path::Path;

/// Draw a run directory's figures; a failure to draw is reported, not fatal
/// (the run's data is complete without them).
pub fn plot_run_dir(dir: &Path) {
    match swarm_plot::plot_run(dir) {
        Ok(files) => tracing::info!("figures: {files:?}"),
        Err(e) => eprintln!("warning: could not draw figures: {e}"),
    }
}
