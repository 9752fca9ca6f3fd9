//! Watching a run: `replay.html`, an interactive 3-D replay that opens in
//! any browser with no server and no network, and `trajectories.gif`, a
//! short animation for documents (`swarm view DIR`, and at the end of
//! `swarm run` / `swarm sim` unless `--no-plots`).
//!
//! **The page** ([`page`]) is hand-written HTML, CSS and ~450 lines of
//! script (~30 kB) plus the data; it draws on a `<canvas>` with the
//! perspective camera of [`camera`]: each agent a sphere of diameter dbar
//! (a shaded disc of radius `F (dbar / 2) / z` at depth z, painted far to
//! near), coloured by agent, failed agents grey, with a 10 s trail; a
//! floor grid (1 m) and axes; mouse-drag rotation, wheel zoom, a time
//! slider, play/pause at 1-50× real time, the time, μa and μp of the frame
//! shown, the μa(t) and μp(t) curves (eqs. 18, 19) with μp* and a cursor
//! at the current time (click to seek), and a picker of the runs for an
//! experiment directory. It was chosen over plotly (4.6 MB of script per
//! page) because it stays small and opens at once: the n = 150, 100 s
//! page is ~0.65 MB (README, "Watching a run", for the measured sizes and
//! times to first frame).
//!
//! **Data** ([`replay`]): at most 500 frames per run, evenly spaced
//! states with the first and last kept; positions quantised to 16 bits
//! per axis over the run's box (error ≤ 0.05 mm on a 6 m box); an
//! experiment page holds at most [`replay::PAGE_AGENT_FRAMES`] agent-frames
//! in all (frames per run cut to `budget / Σ n`).
//!
//! **Files** are written to a temporary name in the same directory and
//! renamed into place only when complete, after every input has been read
//! and checked: a failed view leaves the directory as it was.
//!
//! [`browser`] drives a headless Chromium over the DevTools protocol for
//! the page's end-to-end test and the measuring example
//! (`examples/replay_probe.rs`).

pub mod anim;
pub mod browser;
pub mod camera;
mod error;
pub mod page;
pub mod replay;

pub use error::ViewError;
pub use replay::{RunFiles, RunReplay, DEFAULT_FRAMES};

use std::fs;
use std::path::{Path, PathBuf};

/// What to write.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// Frame budget per run (≥ 2).
    pub frames: usize,
    /// Also write `trajectories.gif` (run directories only).
    pub gif: bool,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            frames: DEFAULT_FRAMES,
            gif: true,
        }
    }
}

/// The name a directory is shown by (its last component, also for `.`).
fn dir_name(dir: &Path) -> String {
    dir.canonicalize()
        .ok()
        .as_deref()
        .unwrap_or(dir)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into())
}

/// Write every output of `dir` under a temporary name, then rename them all
/// into place; on failure remove what was written and leave `dir` as it was
/// (a rename that fails after an earlier one succeeded leaves the earlier
/// file complete and in place).
fn write_atomically(dir: &Path, outputs: &[(&str, Vec<u8>)]) -> Result<Vec<PathBuf>, ViewError> {
    let pid = std::process::id();
    let mut temps: Vec<(PathBuf, PathBuf)> = Vec::new();
    let cleanup = |temps: &[(PathBuf, PathBuf)]| {
        for (t, _) in temps {
            let _ = fs::remove_file(t);
        }
    };
    for (name, bytes) in outputs {
        let tmp = dir.join(format!(".{name}.{pid}.tmp"));
        if let Err(source) = fs::write(&tmp, bytes) {
            let _ = fs::remove_file(&tmp);
            cleanup(&temps);
            return Err(ViewError::Io { path: tmp, source });
        }
        temps.push((tmp, dir.join(name)));
    }
    let mut done = Vec::new();
    for (k, (tmp, dst)) in temps.iter().enumerate() {
        if let Err(source) = fs::rename(tmp, dst) {
            cleanup(&temps[k..]);
            return Err(ViewError::Io {
                path: dst.clone(),
                source,
            });
        }
        done.push(dst.clone());
    }
    Ok(done)
}

/// The runs of an experiment directory `dir/runs/*` that have a
/// `summary.json`, by name, with whether they have a `trajectory.bin`.
fn experiment_runs(dir: &Path) -> Result<Vec<(String, PathBuf, bool)>, ViewError> {
    let runs = dir.join("runs");
    let rd = fs::read_dir(&runs).map_err(|source| ViewError::Io {
        path: runs.clone(),
        source,
    })?;
    let mut v: Vec<(String, PathBuf, bool)> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("summary.json").is_file())
        .map(|p| {
            let has = p.join("trajectory.bin").is_file();
            (dir_name(&p), p, has)
        })
        .collect();
    v.sort();
    Ok(v)
}

/// Write the view of `dir`: for a run directory (`summary.json`)
/// `replay.html` and (with `opts.gif`) `trajectories.gif`; for an
/// experiment directory (`runs/`) `replay.html` with a picker of every run
/// that has a `trajectory.bin`. Returns the files written.
pub fn write_view(dir: &Path, opts: &ViewOptions) -> Result<Vec<PathBuf>, ViewError> {
    if opts.frames < 2 {
        return Err(ViewError::BadOption(format!(
            "invalid --frames {}: at least 2 (the first and the last state)",
            opts.frames
        )));
    }
    if !dir.is_dir() {
        return Err(ViewError::NoDirectory(dir.to_path_buf()));
    }
    if dir.join("summary.json").is_file() {
        let files = RunFiles::read(dir)?;
        let name = dir_name(dir);
        let replay = RunReplay::from_files(&name, &files, opts.frames);
        let title = format!(
            "swarm replay — {name}: {}, n = {}, seed {}",
            replay.strategy, replay.n, replay.seed
        );
        let mut outputs = vec![(
            "replay.html",
            page::replay_html(&title, std::slice::from_ref(&replay)).into_bytes(),
        )];
        if opts.gif {
            let gif = anim::render_gif(&files, &dir.join("trajectories.gif"))?;
            outputs.push(("trajectories.gif", gif));
        }
        return write_atomically(dir, &outputs);
    }
    if dir.join("runs").is_dir() {
        let runs = experiment_runs(dir)?;
        let with: Vec<&(String, PathBuf, bool)> = runs.iter().filter(|r| r.2).collect();
        if with.is_empty() {
            return Err(ViewError::NoRuns(dir.join("runs")));
        }
        let mut total_n = 0usize;
        for (_, p, _) in &with {
            let sp = p.join("summary.json");
            let s = swarm_output::read_summary(&sp).map_err(|e| ViewError::from_read(sp, e))?;
            total_n += s.n_agents.max(1);
        }
        let frames = opts
            .frames
            .min((replay::PAGE_AGENT_FRAMES / total_n).max(2));
        let mut replays = Vec::with_capacity(with.len());
        for (name, p, _) in &with {
            let files = RunFiles::read(p)?;
            replays.push(RunReplay::from_files(name, &files, frames));
        }
        let title = format!("swarm replay — {} ({} runs)", dir_name(dir), replays.len());
        let html = page::replay_html(&title, &replays);
        return write_atomically(dir, &[("replay.html", html.into_bytes())]);
    }
    Err(ViewError::NotARunDirectory(dir.to_path_buf()))
}
