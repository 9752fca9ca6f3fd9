//! Drawing a run's figures with swarm-plot, and its replay page and
//! animation with swarm-view.

use std::path::Path;

/// Draw a run directory's figures and write its `replay.html` and
/// `trajectories.gif`; a failure is reported, not fatal (the run's data is
/// complete without them).
pub fn plot_run_dir(dir: &Path) {
    match swarm_plot::plot_run(dir) {
        Ok(files) => tracing::info!("figures: {files:?}"),
        Err(e) => eprintln!("warning: could not draw figures: {e}"),
    }
    match swarm_view::write_view(dir, &swarm_view::ViewOptions::default()) {
        Ok(files) => tracing::info!("replay: {files:?}"),
        Err(e) => eprintln!("warning: could not write the replay page and animation: {e}"),
    }
}
