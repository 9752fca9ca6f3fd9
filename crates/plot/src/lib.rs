//! Figures of the paper's case study (§V) from run directories (SPEC §6).
//!
//! Every figure is written twice, as `<stem>.png` (raster, the reference
//! rendering) and `<stem>.svg` (vector). The PNG text is rasterised with
//! DejaVu Sans, which is embedded in the binary (`fonts/DejaVuSans.ttf`,
//! Bitstream Vera license, see `fonts/LICENSE-DejaVu.txt`) and registered
//! with plotters under the family name `sans-serif`; no system font is
//! needed at run time. The SVG files reference the family `sans-serif` by
//! name, so a viewer renders them with its own sans-serif font.
//!
//! | function | paper figure |
//! |---|---|
//! | [`plot_metric_bands`] | Fig. 3 (dSMPC, n = 20): mean / min-max / median of μa(t) and μp(t) over runs, with μa* = 1 and μp* in green; Figs. 5 and 6 (cSMPC, dCLF) with the dSMPC set drawn faintly behind (`faint`) |
//! | [`plot_trajectories`] | Fig. 4: swarm trajectories, (a) planar x-y view, (b) 3-D view; start = black circles, end = blue stars |
//! | [`plot_solve_time_boxes`] | Fig. 7: box plot of the solve times per swarm size n (log axis when the data span more than two decades), with the mean marked |
//! | [`plot_lines`] | a study's summary: one line per variant against n (e.g. the packing study's μδ) |
//! | [`plot_run`] | one run directory: `metrics.png/svg` (Fig. 3 layout, a single run) and `trajectories.png/svg` (Fig. 4) |
//!
//! [`series_from_run`] loads the [`Series`] that [`plot_metric_bands`]
//! takes from a run directory. Nothing here panics on bad or missing
//! input files; every failure is a [`PlotError`] naming the file.
//!
//! One module per figure (`bands`: Figs. 3, 5 and 6; `trajectories`:
//! Fig. 4; `solve_times`: Fig. 7; `lines`: a study's summary) over the
//! drawing helpers they share in `draw` (the font, the two backends, the
//! axes' and legends' style, markers, number labels).

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use swarm_output::Trajectory;

mod bands;
mod draw;
mod lines;
mod solve_times;
mod trajectories;

pub use bands::plot_metric_bands;
pub use draw::{register_embedded_font, FONT_FAMILY};
pub use lines::{plot_lines, Line};
pub use solve_times::plot_solve_time_boxes;
pub use trajectories::plot_trajectories;

/// Why a figure could not be made. Every variant names the file concerned.
#[derive(Debug)]
pub enum PlotError {
    /// A file could not be read, created or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// An input file (or, for in-memory input, the figure being made) holds
    /// data that cannot be plotted: malformed, empty, inconsistent.
    Data {
        /// The input file, or the output stem for in-memory input.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// plotters failed to draw or encode the figure.
    Draw {
        /// The output file.
        path: PathBuf,
        /// plotters' error.
        message: String,
    },
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            PlotError::Data { path, message } => {
                write!(f, "{}: bad data: {message}", path.display())
            }
            PlotError::Draw { path, message } => {
                write!(f, "{}: drawing failed: {message}", path.display())
            }
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl PlotError {
    pub(crate) fn data(path: &Path, message: impl Into<String>) -> PlotError {
        PlotError::Data {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// Classify an error of a `swarm_output` reader: `InvalidData` is bad
    /// content, anything else is the file system.
    fn from_read(path: &Path, e: io::Error) -> PlotError {
        if e.kind() == io::ErrorKind::InvalidData {
            let msg = e.to_string();
            let prefix = format!("{}: ", path.display());
            let msg = msg.strip_prefix(&prefix).map(str::to_string).unwrap_or(msg);
            PlotError::data(path, msg)
        } else {
            PlotError::Io {
                path: path.to_path_buf(),
                source: e,
            }
        }
    }
}

/// One run's metric time series (from `metrics.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Name of the set the run belongs to, used in legends (for
    /// [`series_from_run`]: the strategy, e.g. `dSMPC`).
    pub label: String,
    /// Time of each recorded state, s.
    pub time_s: Vec<f64>,
    /// Aggregation ratio μa at each time.
    pub mu_a: Vec<f64>,
    /// Packing density ratio μp at each time.
    pub mu_p: Vec<f64>,
}

/// The paper's spelling of a strategy name (`dsmpc` → `dSMPC`, ...).
fn strategy_name(s: &str) -> String {
    match s.to_ascii_lowercase().as_str() {
        "dsmpc" => "dSMPC".into(),
        "csmpc" => "cSMPC".into(),
        "dclf" => "dCLF".into(),
        _ => s.to_string(),
    }
}

/// `summary.json` of `dir` if it exists; an error if it exists but cannot be read.
fn optional_summary(dir: &Path) -> Result<Option<swarm_output::Summary>, PlotError> {
    let path = dir.join("summary.json");
    if !path.exists() {
        return Ok(None);
    }
    swarm_output::read_summary(&path)
        .map(Some)
        .map_err(|e| PlotError::from_read(&path, e))
}

/// Load the metric series of the run directory `dir` from its
/// `metrics.csv` (required). The label is the strategy from `summary.json`
/// (e.g. `dSMPC`) or, when there is no `summary.json` (e.g. an unfinished
/// `.partial` directory), the directory's name.
pub fn series_from_run(dir: &Path) -> Result<Series, PlotError> {
    let path = dir.join("metrics.csv");
    let rows = swarm_output::read_metrics(&path).map_err(|e| PlotError::from_read(&path, e))?;
    if rows.is_empty() {
        return Err(PlotError::data(&path, "no data rows"));
    }
    let label = match optional_summary(dir)? {
        Some(s) => strategy_name(&s.strategy),
        None => dir
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".into()),
    };
    Ok(Series {
        label,
        time_s: rows.iter().map(|r| r.time_s).collect(),
        mu_a: rows.iter().map(|r| r.mu_a).collect(),
        mu_p: rows.iter().map(|r| r.mu_p).collect(),
    })
}

// ---------------------------------------------------------------------------
// One run directory.

/// The figures of one run directory `dir`: `dir/metrics.png|svg` (μa and μp
/// over time, with μp* when `summary.json` knows it; [`plot_metric_bands`]
/// with the single run) and `dir/trajectories.png|svg`
/// ([`plot_trajectories`]). `metrics.csv` is required; `summary.json` is
/// optional (titles and μp* come from it); the trajectory figure is skipped
/// when there is no `trajectory.bin`. Returns the paths written.
pub fn plot_run(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    // Every input is read before anything is drawn, and the figures are
    // drawn under temporary names (`metrics.tmp.png`) and renamed only
    // once all of them are done: a bad input or a failed drawing leaves the
    // directory as it was (it once wrote metrics.png/.svg, then failed on a
    // truncated trajectory.bin).
    let series = series_from_run(dir)?;
    let summary = optional_summary(dir)?;
    let tpath = dir.join("trajectory.bin");
    let traj = if tpath.exists() {
        Some(Trajectory::read(&tpath).map_err(|e| PlotError::from_read(&tpath, e))?)
    } else {
        None
    };
    let what = match &summary {
        Some(s) => format!(
            "{}, n = {}, seed {}",
            strategy_name(&s.strategy),
            s.n_agents,
            s.seed
        ),
        None => series.label.clone(),
    };
    let mu_p_opt = summary.as_ref().and_then(|s| s.mu_p_opt);
    let stems = [dir.join("metrics.tmp"), dir.join("trajectories.tmp")];
    let drawn = (|| -> Result<Vec<PathBuf>, PlotError> {
        let mut out = plot_metric_bands(
            std::slice::from_ref(&series),
            None,
            mu_p_opt,
            &format!("Performance metrics ({what})"),
            &stems[0],
        )?;
        if let Some(traj) = &traj {
            let title = format!("Swarm trajectories ({what})");
            out.extend(
                plot_trajectories(traj, &stems[1], &title).map_err(|e| match e {
                    // In-memory data errors concern the file it came from.
                    PlotError::Data { message, .. } => PlotError::Data {
                        path: tpath.clone(),
                        message,
                    },
                    other => other,
                })?,
            );
        }
        Ok(out)
    })();
    let staged = match drawn {
        Ok(p) => p,
        Err(e) => {
            for stem in &stems {
                for ext in ["png", "svg"] {
                    let _ = std::fs::remove_file(draw::with_suffix(stem, ext));
                }
            }
            return Err(e);
        }
    };
    let mut done = Vec::with_capacity(staged.len());
    for p in staged {
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().replacen(".tmp.", ".", 1))
            .unwrap_or_default();
        let to = dir.join(name);
        std::fs::rename(&p, &to).map_err(|source| PlotError::Io {
            path: to.clone(),
            source,
        })?;
        done.push(to);
    }
    Ok(done)
}
