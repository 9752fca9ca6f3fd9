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

use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use swarm_output::Trajectory;

mod lines;
pub use lines::{plot_lines, Line};

/// The embedded font (DejaVu Sans, Bitstream Vera license).
static FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The family name the embedded font is registered under (plotters' default
/// family, so every text plotters draws uses it).
pub const FONT_FAMILY: &str = "sans-serif";

/// Most points drawn per line of a metric figure.
const MAX_METRIC_POINTS: usize = 2000;
/// Most points drawn per agent in a trajectory figure.
const MAX_TRAJ_POINTS: usize = 500;

const C_BLUE: RGBColor = RGBColor(0, 70, 220);
const C_RED: RGBColor = RGBColor(215, 25, 28);
const C_GREEN: RGBColor = RGBColor(0, 150, 40);
const C_STAR: RGBColor = RGBColor(0, 60, 230);
/// MATLAB's default line colours, cycled over agents (the paper's style).
const AGENT_COLORS: [RGBColor; 7] = [
    RGBColor(0, 114, 189),
    RGBColor(217, 83, 25),
    RGBColor(237, 177, 32),
    RGBColor(126, 47, 142),
    RGBColor(119, 172, 48),
    RGBColor(77, 190, 238),
    RGBColor(162, 20, 47),
];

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
    fn data(path: &Path, message: impl Into<String>) -> PlotError {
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
// Infrastructure: font, output files, one drawing routine for both backends.

/// Register the embedded font with plotters under [`FONT_FAMILY`] (once per
/// process), so that text drawn by another crate's plotters backend (e.g.
/// `swarm-view`'s animation) needs no system font either.
pub fn register_embedded_font() -> Result<(), String> {
    ensure_font()
}

fn ensure_font() -> Result<(), String> {
    static OK: OnceLock<bool> = OnceLock::new();
    if *OK.get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok()) {
        Ok(())
    } else {
        Err("the embedded font fonts/DejaVuSans.ttf could not be parsed".into())
    }
}

fn text(size: f64) -> TextStyle<'static> {
    TextStyle::from((FONT_FAMILY, size).into_font())
}

/// `plotters` error → message.
fn de<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// A figure drawable on any backend.
trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

fn with_suffix(stem: &Path, ext: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}

/// Draw `fig` into `<stem>.png` and `<stem>.svg`.
fn write_figure(fig: &impl Figure, stem: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let png = with_suffix(stem, "png");
    let svg = with_suffix(stem, "svg");
    ensure_font().map_err(|message| PlotError::Draw {
        path: png.clone(),
        message,
    })?;
    if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent).map_err(|source| PlotError::Io {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    // Fail with an Io error naming the file (rather than a backend error at
    // the end of drawing) when it cannot be created.
    for p in [&png, &svg] {
        fs::File::create(p).map_err(|source| PlotError::Io {
            path: p.clone(),
            source,
        })?;
    }
    let size = fig.size();
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(de)
            .and_then(|_| fig.draw(&root))
            .and_then(|_| root.present().map_err(de))
            .map_err(|message| PlotError::Draw {
                path: png.clone(),
                message,
            })?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(de)
            .and_then(|_| fig.draw(&root))
            .and_then(|_| root.present().map_err(de))
            .map_err(|message| PlotError::Draw {
                path: svg.clone(),
                message,
            })?;
    }
    Ok(vec![png, svg])
}

/// At most `max` indices into `0..len`, evenly strided, always including the last.
fn sample_indices(len: usize, max: usize) -> Vec<usize> {
    if len == 0 {
        return Vec::new();
    }
    let stride = len.div_ceil(max.max(2) - 1).max(1);
    let mut v: Vec<usize> = (0..len).step_by(stride).collect();
    if v.last() != Some(&(len - 1)) {
        v.push(len - 1);
    }
    v
}

/// Finite points of a line.
fn finite_xy(x: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    x.iter()
        .zip(y)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect()
}

fn legend_line(color: RGBAColor, width: u32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(width))
}

// ---------------------------------------------------------------------------
// Figs. 3, 5, 6: metric bands.

/// Statistics over a set of runs of one metric, on a common time grid.
struct Band {
    label: String,
    runs: usize,
    t: Vec<f64>,
    mean: Vec<f64>,
    min: Vec<f64>,
    max: Vec<f64>,
    median: Vec<f64>,
}

impl Band {
    fn y_max(&self) -> f64 {
        self.max
            .iter()
            .chain(&self.mean)
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    }
}

/// Align `runs` on the shortest one's length, downsample, and compute the
/// bands of μa and μp. The median run is the one with the median final μp.
fn bands(runs: &[Series], what: &str, stem: &Path) -> Result<(Band, Band), PlotError> {
    if runs.is_empty() {
        return Err(PlotError::data(stem, format!("no {what} runs to plot")));
    }
    let len = runs
        .iter()
        .map(|r| r.time_s.len().min(r.mu_a.len()).min(r.mu_p.len()))
        .min()
        .unwrap_or(0);
    if len == 0 {
        let bad = runs
            .iter()
            .find(|r| r.time_s.is_empty() || r.mu_a.is_empty() || r.mu_p.is_empty());
        let name = bad.map(|r| r.label.as_str()).unwrap_or("?");
        return Err(PlotError::data(
            stem,
            format!("{what} run {name:?} has no samples"),
        ));
    }
    let idx = sample_indices(len, MAX_METRIC_POINTS);
    let t: Vec<f64> = idx.iter().map(|&k| runs[0].time_s[k]).collect();
    let mut order: Vec<usize> = (0..runs.len()).collect();
    order.sort_by(|&a, &b| runs[a].mu_p[len - 1].total_cmp(&runs[b].mu_p[len - 1]));
    let median_run = &runs[order[(runs.len() - 1) / 2]];
    let make = |get: &dyn Fn(&Series) -> &[f64]| {
        let mut b = Band {
            label: runs[0].label.clone(),
            runs: runs.len(),
            t: t.clone(),
            mean: Vec::with_capacity(idx.len()),
            min: Vec::with_capacity(idx.len()),
            max: Vec::with_capacity(idx.len()),
            median: idx.iter().map(|&k| get(median_run)[k]).collect(),
        };
        for &k in &idx {
            let vals = runs.iter().map(|r| get(r)[k]).filter(|v| v.is_finite());
            let (mut n, mut s, mut lo, mut hi) = (0usize, 0.0, f64::INFINITY, f64::NEG_INFINITY);
            for v in vals {
                n += 1;
                s += v;
                lo = lo.min(v);
                hi = hi.max(v);
            }
            let (m, lo, hi) = if n == 0 {
                (f64::NAN, f64::NAN, f64::NAN)
            } else {
                (s / n as f64, lo, hi)
            };
            b.mean.push(m);
            b.min.push(lo);
            b.max.push(hi);
        }
        b
    };
    Ok((make(&|r: &Series| &r.mu_a), make(&|r: &Series| &r.mu_p)))
}

struct MetricFigure {
    title: String,
    a: Band,
    p: Band,
    faint: Option<(Band, Band)>,
    mu_p_opt: Option<f64>,
}

/// One panel: a metric's band (and optional faint comparison set).
struct Panel<'a> {
    caption: &'a str,
    y_desc: &'a str,
    band: &'a Band,
    faint: Option<&'a Band>,
    target: Option<(f64, String)>,
    y_range: (f64, f64),
    t_max: f64,
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .caption(p.caption, text(20.0))
        .margin(10)
        .margin_right(25)
        .x_label_area_size(48)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..p.t_max, p.y_range.0..p.y_range.1)
        .map_err(de)?;
    chart
        .configure_mesh()
        .max_light_lines(4)
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .x_label_formatter(&num)
        .y_label_formatter(&num)
        .x_desc("t [s]")
        .y_desc(p.y_desc)
        .axis_desc_style(text(19.0))
        .label_style(text(15.0))
        .draw()
        .map_err(de)?;

    if let Some(f) = p.faint {
        let faint_blue = C_BLUE.mix(0.28);
        if f.runs > 1 {
            let faint_red = C_RED.mix(0.22);
            chart
                .draw_series(LineSeries::new(
                    finite_xy(&f.t, &f.min),
                    faint_red.stroke_width(1),
                ))
                .map_err(de)?;
            chart
                .draw_series(LineSeries::new(
                    finite_xy(&f.t, &f.max),
                    faint_red.stroke_width(1),
                ))
                .map_err(de)?
                .label(format!("{}: min / max", f.label))
                .legend(legend_line(faint_red, 2));
        }
        let lbl = if f.runs > 1 {
            format!("{}: mean of {} runs", f.label, f.runs)
        } else {
            f.label.clone()
        };
        chart
            .draw_series(LineSeries::new(
                finite_xy(&f.t, &f.mean),
                faint_blue.stroke_width(2),
            ))
            .map_err(de)?
            .label(lbl)
            .legend(legend_line(faint_blue, 2));
    }

    let b = p.band;
    if b.runs > 1 {
        let mut poly = finite_xy(&b.t, &b.max);
        poly.extend(finite_xy(&b.t, &b.min).into_iter().rev());
        let fill = C_RED.mix(0.10);
        chart
            .draw_series(std::iter::once(Polygon::new(poly, fill.filled())))
            .map_err(de)?;
        let red = C_RED.to_rgba();
        chart
            .draw_series(LineSeries::new(
                finite_xy(&b.t, &b.min),
                red.stroke_width(1),
            ))
            .map_err(de)?;
        chart
            .draw_series(LineSeries::new(
                finite_xy(&b.t, &b.max),
                red.stroke_width(1),
            ))
            .map_err(de)?
            .label(format!("{}: min / max", b.label))
            .legend(legend_line(red, 2));
    }
    if let Some((y, lbl)) = &p.target {
        let g = C_GREEN.to_rgba();
        chart
            .draw_series(LineSeries::new(
                vec![(0.0, *y), (p.t_max, *y)],
                g.stroke_width(2),
            ))
            .map_err(de)?
            .label(lbl.clone())
            .legend(legend_line(g, 2));
    }
    if b.runs > 1 {
        let k = BLACK.to_rgba();
        chart
            .draw_series(LineSeries::new(
                finite_xy(&b.t, &b.median),
                k.stroke_width(1),
            ))
            .map_err(de)?
            .label(format!("{}: median run", b.label))
            .legend(legend_line(k, 2));
    }
    let blue = C_BLUE.to_rgba();
    let lbl = if b.runs > 1 {
        format!("{}: mean of {} runs", b.label, b.runs)
    } else {
        b.label.clone()
    };
    chart
        .draw_series(LineSeries::new(
            finite_xy(&b.t, &b.mean),
            blue.stroke_width(2),
        ))
        .map_err(de)?
        .label(lbl)
        .legend(legend_line(blue, 2));

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .margin(12)
        .label_font(text(15.0))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()
        .map_err(de)?;
    Ok(())
}

impl Figure for MetricFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 860)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let body = root.titled(&self.title, text(24.0)).map_err(de)?;
        let panels = body.split_evenly((2, 1));
        let faint_end = self.faint.as_ref().and_then(|(a, _)| a.t.last().copied());
        let t_max = [self.a.t.last().copied(), faint_end]
            .into_iter()
            .flatten()
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let t_max = if t_max > 0.0 { t_max } else { 1.0 };

        let a_max = [
            Some(self.a.y_max()),
            self.faint.as_ref().map(|(a, _)| a.y_max()),
        ]
        .into_iter()
        .flatten()
        .fold(1.0, f64::max);
        draw_panel(
            &panels[0],
            &Panel {
                caption: "(a) aggregation ratio μₐ(t)",
                y_desc: "μₐ",
                band: &self.a,
                faint: self.faint.as_ref().map(|(a, _)| a),
                target: Some((1.0, "μₐ* = 1".into())),
                y_range: (0.0, a_max * 1.05),
                t_max,
            },
        )?;

        let p_max = [
            Some(self.p.y_max()),
            self.faint.as_ref().map(|(_, p)| p.y_max()),
            self.mu_p_opt,
        ]
        .into_iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
        let p_max = if p_max > 0.0 { p_max * 1.12 } else { 1.0 };
        draw_panel(
            &panels[1],
            &Panel {
                caption: "(b) packing density ratio μₚ(t)",
                y_desc: "μₚ",
                band: &self.p,
                faint: self.faint.as_ref().map(|(_, p)| p),
                target: self
                    .mu_p_opt
                    .filter(|v| v.is_finite())
                    .map(|v| (v, format!("μₚ* = {v:.3}"))),
                y_range: (0.0, p_max),
                t_max,
            },
        )?;
        Ok(())
    }
}

/// Figs. 3, 5 and 6: the time evolution of μa (top panel) and μp (bottom
/// panel) over a set of runs: the mean over `runs` (blue), its min/max band
/// (red lines over a light red fill), the median run (black; the run with
/// the median final μp), μa* = 1 and `mu_p_opt` (green), and, when `faint`
/// is given, that set's mean and min/max drawn semi-transparently behind
/// (the paper draws dSMPC so behind cSMPC in Fig. 5 and dCLF in Fig. 6).
///
/// With a single run only that run is drawn (blue) — mean, band and median
/// coincide. Runs are assumed to share the sampling grid; they are truncated
/// to the shortest and thinned to at most 2000 points. Writes
/// `<out_stem>.png` and `<out_stem>.svg` and returns their paths.
pub fn plot_metric_bands(
    runs: &[Series],
    faint: Option<&[Series]>,
    mu_p_opt: Option<f64>,
    title: &str,
    out_stem: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let (a, p) = bands(runs, "main", out_stem)?;
    let faint = match faint {
        Some(f) if !f.is_empty() => Some(bands(f, "faint", out_stem)?),
        _ => None,
    };
    write_figure(
        &MetricFigure {
            title: title.to_string(),
            a,
            p,
            faint,
            mu_p_opt,
        },
        out_stem,
    )
}

// ---------------------------------------------------------------------------
// Fig. 4: trajectories.

/// The marker shapes plotters does not have.
#[derive(Clone, Copy)]
enum Shape {
    /// Filled five-pointed star with a dark outline.
    Star,
    /// '+'.
    Plus,
    /// Filled diamond with a black outline.
    Diamond,
}

/// A marker of `size` px (outer radius / half-width) at a chart coordinate.
/// (plotters' composed `EmptyElement`s would need a `'static` backend.)
struct Marker<C> {
    at: C,
    shape: Shape,
    size: f64,
    color: RGBColor,
}

impl<C> Marker<C> {
    fn new(at: C, shape: Shape, size: f64, color: RGBColor) -> Self {
        Marker {
            at,
            shape,
            size,
            color,
        }
    }
}

impl<'a, C: 'a> PointCollection<'a, C> for &'a Marker<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for Marker<C> {
    fn draw<I: Iterator<Item = (i32, i32)>>(
        &self,
        mut pos: I,
        backend: &mut DB,
        _: (u32, u32),
    ) -> Result<(), plotters_backend::DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else {
            return Ok(());
        };
        let r = self.size;
        let at = |dx: f64, dy: f64| (x + dx.round() as i32, y + dy.round() as i32);
        match self.shape {
            Shape::Star => {
                let pts: Vec<(i32, i32)> = (0..10)
                    .map(|k| {
                        let rad = if k % 2 == 0 { r } else { r * 0.45 };
                        let a =
                            std::f64::consts::PI * f64::from(k) / 5.0 - std::f64::consts::FRAC_PI_2;
                        at(rad * a.cos(), rad * a.sin())
                    })
                    .collect();
                backend.fill_polygon(pts.iter().copied(), &self.color.filled())?;
                let mut outline = pts.clone();
                outline.push(pts[0]);
                backend.draw_path(outline, &RGBColor(0, 0, 110).stroke_width(1))
            }
            Shape::Plus => {
                let st = self.color.stroke_width(1);
                backend.draw_line(at(-r, 0.0), at(r, 0.0), &st)?;
                backend.draw_line(at(0.0, -r), at(0.0, r), &st)
            }
            Shape::Diamond => {
                let pts = vec![at(0.0, -r), at(r, 0.0), at(0.0, r), at(-r, 0.0)];
                backend.fill_polygon(pts.iter().copied(), &self.color.filled())?;
                let mut outline = pts.clone();
                outline.push(pts[0]);
                backend.draw_path(outline, &BLACK.stroke_width(1))
            }
        }
    }
}

struct TrajFigure {
    title: String,
    /// Per agent: the sampled positions.
    paths: Vec<Vec<(f64, f64, f64)>>,
    n_steps: usize,
    dt: f64,
    center: (f64, f64, f64),
    half: f64,
}

impl Figure for TrajFigure {
    fn size(&self) -> (u32, u32) {
        (1500, 760)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let body = root.titled(&self.title, text(24.0)).map_err(de)?;
        let (left, right) = body.split_horizontally(740);
        let (cx, cy, cz) = self.center;
        let h = self.half;
        // Lighter lines and smaller markers for large swarms.
        let big = self.paths.len() > 60;
        let (lw, r_star, r_circ) = if big { (1, 6.0, 4) } else { (2, 8.0, 5) };
        let starts = || self.paths.iter().filter_map(|p| p.first().copied());
        let ends = || self.paths.iter().filter_map(|p| p.last().copied());

        // (a) planar view, equal axes.
        let mut chart = ChartBuilder::on(&left)
            .caption("(a) planar view", text(20.0))
            .margin(15)
            .x_label_area_size(48)
            .y_label_area_size(62)
            .build_cartesian_2d((cx - h)..(cx + h), (cy - h)..(cy + h))
            .map_err(de)?;
        chart
            .configure_mesh()
            .max_light_lines(4)
            .light_line_style(BLACK.mix(0.04))
            .bold_line_style(BLACK.mix(0.12))
            .x_label_formatter(&num)
            .y_label_formatter(&num)
            .x_desc("x [m]")
            .y_desc("y [m]")
            .axis_desc_style(text(19.0))
            .label_style(text(15.0))
            .draw()
            .map_err(de)?;
        for (i, p) in self.paths.iter().enumerate() {
            let c = AGENT_COLORS[i % AGENT_COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    p.iter().map(|q| (q.0, q.1)),
                    c.stroke_width(lw),
                ))
                .map_err(de)?;
        }
        chart
            .draw_series(starts().map(|q| Circle::new((q.0, q.1), r_circ, BLACK.stroke_width(2))))
            .map_err(de)?
            .label("start")
            .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.stroke_width(2)));
        chart
            .draw_series(ends().map(|q| Marker::new((q.0, q.1), Shape::Star, r_star, C_STAR)))
            .map_err(de)?
            .label("end")
            .legend(|(x, y)| Marker::new((x + 10, y), Shape::Star, 8.0, C_STAR));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .margin(10)
            .label_font(text(15.0))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .draw()
            .map_err(de)?;

        // (b) spatial view. plotters' 3-D Y axis is vertical, and its frame
        // is drawn left-handed: chart (X, Y, Z) = world (x, z, -y) keeps the
        // world frame right-handed on screen (the Z labels show -Z = y).
        let zc = -cy;
        let mut chart = ChartBuilder::on(&right)
            .caption("(b) spatial view", text(20.0))
            .margin(20)
            .build_cartesian_3d((cx - h)..(cx + h), (cz - h)..(cz + h), (zc - h)..(zc + h))
            .map_err(de)?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.65;
            pb.pitch = 0.35;
            pb.scale = 0.82;
            pb.into_matrix()
        });
        chart
            .configure_axes()
            .light_grid_style(BLACK.mix(0.06))
            .bold_grid_style(BLACK.mix(0.15))
            .axis_panel_style(RGBColor(235, 235, 235).mix(0.5))
            .max_light_lines(1)
            .label_style(text(13.0))
            .x_formatter(&num)
            .y_formatter(&num)
            .z_formatter(&|v: &f64| num(&-v))
            .draw()
            .map_err(de)?;
        for (i, p) in self.paths.iter().enumerate() {
            let c = AGENT_COLORS[i % AGENT_COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    p.iter().map(|q| (q.0, q.2, -q.1)),
                    c.stroke_width(lw),
                ))
                .map_err(de)?;
        }
        chart
            .draw_series(
                starts().map(|q| Circle::new((q.0, q.2, -q.1), r_circ, BLACK.stroke_width(2))),
            )
            .map_err(de)?;
        chart
            .draw_series(ends().map(|q| Marker::new((q.0, q.2, -q.1), Shape::Star, r_star, C_STAR)))
            .map_err(de)?;
        // Axis names, just beyond the middle of each labelled edge.
        let lab = text(18.0);
        let names = [
            ("x [m]", (cx, cz - h, zc + 1.35 * h)),
            ("y [m]", (cx + 1.35 * h, cz - h, zc)),
            ("z [m]", (cx - 1.25 * h, cz + 1.1 * h, zc - h)),
        ];
        chart
            .draw_series(
                names
                    .iter()
                    .map(|(s, c)| Text::new(s.to_string(), *c, lab.clone())),
            )
            .map_err(de)?;

        let info = format!(
            "{} agents, {} recorded states, T = {} s",
            self.paths.len(),
            self.n_steps,
            self.dt
        );
        right
            .draw(&Text::new(
                info,
                (20, right.dim_in_pixel().1 as i32 - 28),
                text(14.0).color(&BLACK.mix(0.7)),
            ))
            .map_err(de)?;
        Ok(())
    }
}

/// Fig. 4: the swarm's trajectories, (a) planar x-y view and (b) 3-D view,
/// one thin line per agent (MATLAB's colour cycle), start positions as black
/// circles, end positions as blue stars, axes in metres with equal scales.
/// Long trajectories are thinned to at most 500 points per agent. Writes
/// `<out_stem>.png` and `<out_stem>.svg` and returns their paths.
pub fn plot_trajectories(
    traj: &Trajectory,
    out_stem: &Path,
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    let n = traj.n_agents;
    if n == 0 {
        return Err(PlotError::data(out_stem, "trajectory has no agents"));
    }
    if !traj.states.len().is_multiple_of(n) {
        return Err(PlotError::data(
            out_stem,
            format!(
                "trajectory holds {} states, not a multiple of n_agents = {n}",
                traj.states.len()
            ),
        ));
    }
    let k1 = traj.recorded_states();
    if k1 == 0 {
        return Err(PlotError::data(out_stem, "trajectory holds no states"));
    }
    let idx = sample_indices(k1, MAX_TRAJ_POINTS);
    let paths: Vec<Vec<(f64, f64, f64)>> = (0..n)
        .map(|i| {
            idx.iter()
                .filter_map(|&k| traj.state(k, i))
                .filter(|s| s[0].is_finite() && s[1].is_finite() && s[2].is_finite())
                .map(|s| (s[0], s[1], s[2]))
                .collect()
        })
        .collect();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for q in paths.iter().flatten() {
        for (d, v) in [q.0, q.1, q.2].into_iter().enumerate() {
            lo[d] = lo[d].min(v);
            hi[d] = hi[d].max(v);
        }
    }
    if !lo[0].is_finite() {
        return Err(PlotError::data(
            out_stem,
            "trajectory holds no finite positions",
        ));
    }
    let center = (
        (lo[0] + hi[0]) / 2.0,
        (lo[1] + hi[1]) / 2.0,
        (lo[2] + hi[2]) / 2.0,
    );
    let span = (0..3).map(|d| hi[d] - lo[d]).fold(0.0, f64::max);
    let half = (span / 2.0 * 1.08).max(0.5);
    write_figure(
        &TrajFigure {
            title: title.to_string(),
            paths,
            n_steps: k1,
            dt: traj.dt,
            center,
            half,
        },
        out_stem,
    )
}

// ---------------------------------------------------------------------------
// Fig. 7: solve-time box plots.

/// Tukey box statistics of one group (whiskers at the most extreme data
/// within 1.5 IQR of the box, MATLAB's default).
struct BoxStats {
    n: usize,
    count: usize,
    q1: f64,
    median: f64,
    q3: f64,
    lo: f64,
    hi: f64,
    mean: f64,
    outliers: Vec<f64>,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * q;
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 < sorted.len() {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    } else {
        sorted[i]
    }
}

/// `None` when the group holds no usable value.
fn box_stats(n: usize, values: &[f64], positive_only: bool) -> Option<BoxStats> {
    let mut v: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && (!positive_only || *x > 0.0))
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_unstable_by(f64::total_cmp);
    let (q1, median, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
    let iqr = q3 - q1;
    let (fence_lo, fence_hi) = (q1 - 1.5 * iqr, q3 + 1.5 * iqr);
    let lo = v.iter().copied().find(|&x| x >= fence_lo).unwrap_or(q1);
    let hi = v
        .iter()
        .rev()
        .copied()
        .find(|&x| x <= fence_hi)
        .unwrap_or(q3);
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let outliers = v
        .iter()
        .copied()
        .filter(|&x| x < fence_lo || x > fence_hi)
        .collect();
    Some(BoxStats {
        n,
        count: v.len(),
        q1,
        median,
        q3,
        lo,
        hi,
        mean,
        outliers,
    })
}

struct BoxFigure {
    title: String,
    boxes: Vec<Option<BoxStats>>,
    labels: Vec<usize>,
    log: bool,
    y: (f64, f64),
}

/// The boxes, in data coordinates (x = 1, 2, ...), on any y axis.
fn draw_boxes<'a, DB: DrawingBackend + 'a, CT: CoordTranslate<From = (f64, f64)>>(
    chart: &mut ChartContext<'a, DB, CT>,
    fig: &BoxFigure,
) -> Result<(), String> {
    let blue = C_BLUE.to_rgba();
    let red = C_RED.to_rgba();
    let w = 0.28;
    // Thin the outliers: one marker per 1/400 of the y range (per box).
    let bin = |y: f64| -> i64 {
        let (a, b) = fig.y;
        let r = if fig.log {
            (y.ln() - a.ln()) / (b.ln() - a.ln())
        } else {
            (y - a) / (b - a)
        };
        (r * 400.0).round() as i64
    };
    let mut first = true;
    for (j, b) in fig.boxes.iter().enumerate() {
        let Some(b) = b else { continue };
        let x = (j + 1) as f64;
        let whisk = BLACK.stroke_width(1);
        for (from, to) in [(b.q3, b.hi), (b.q1, b.lo)] {
            chart
                .draw_series(DashedLineSeries::new(vec![(x, from), (x, to)], 5, 4, whisk))
                .map_err(de)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(x - w / 2.0, to), (x + w / 2.0, to)],
                    whisk,
                )))
                .map_err(de)?;
        }
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x - w, b.q1), (x + w, b.q3)],
                blue.stroke_width(2),
            )))
            .map_err(de)?;
        let med = chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(x - w, b.median), (x + w, b.median)],
                red.stroke_width(2),
            )))
            .map_err(de)?;
        if first {
            med.label("median (box: quartiles, whiskers: 1.5 IQR)")
                .legend(legend_line(red, 2));
        }
        let mut seen = std::collections::BTreeSet::new();
        let outl: Vec<f64> = b
            .outliers
            .iter()
            .copied()
            .filter(|&y| seen.insert(bin(y)))
            .collect();
        let out = chart
            .draw_series(
                outl.into_iter()
                    .map(|y| Marker::new((x, y), Shape::Plus, 4.0, C_RED)),
            )
            .map_err(de)?;
        if first {
            out.label("outliers")
                .legend(|(px, py)| Marker::new((px + 12, py), Shape::Plus, 4.0, C_RED));
        }
        let mean = chart
            .draw_series(std::iter::once(Marker::new(
                (x, b.mean),
                Shape::Diamond,
                6.0,
                C_GREEN,
            )))
            .map_err(de)?;
        if first {
            mean.label("mean")
                .legend(|(px, py)| Marker::new((px + 12, py), Shape::Diamond, 6.0, C_GREEN));
        }
        first = false;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .margin(12)
        .label_font(text(15.0))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()
        .map_err(de)?;
    Ok(())
}

fn box_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.margin(15)
        .margin_right(30)
        .x_label_area_size(50)
        .y_label_area_size(85);
    b
}

/// Axis number: `1` rather than `1.0`, `0.45` rather than `0.45000000001`.
fn num(v: &f64) -> String {
    let r = (v * 1e6).round() / 1e6;
    if r == 0.0 {
        "0".into()
    } else {
        format!("{r}")
    }
}

/// `2.5e-4` → `2.5·10⁻⁴`, `1e-3` → `10⁻³`.
fn sci_label(v: f64) -> String {
    if v <= 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let e = v.log10().floor() as i32;
    let m = v / 10f64.powi(e);
    let (m, e) = if (m - 10.0).abs() < 1e-6 {
        (1.0, e + 1)
    } else {
        (m, e)
    };
    let sup: String = e
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect();
    if (m - 1.0).abs() < 1e-6 {
        format!("10{sup}")
    } else {
        format!("{}·10{sup}", (m * 10.0).round() / 10.0)
    }
}

impl Figure for BoxFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let body = root.titled(&self.title, text(24.0)).map_err(de)?;
        let k = self.boxes.len();
        let labels = self.labels.clone();
        let counts: Vec<usize> = self
            .boxes
            .iter()
            .map(|b| b.as_ref().map_or(0, |b| b.count))
            .collect();
        let fmt_x = move |x: &f64| {
            let j = x.round() as usize;
            if (x - x.round()).abs() < 1e-6 && (1..=labels.len()).contains(&j) {
                labels[j - 1].to_string()
            } else {
                String::new()
            }
        };
        let x_desc = if counts.contains(&0) {
            "swarm size n (groups without data are empty)".to_string()
        } else {
            "swarm size n".to_string()
        };
        // At most k + 1 ticks on a range of length k + 0.2: plotters picks
        // step 1, one tick per box (the formatter blanks any other).
        let x_range = 0.4..(k as f64 + 0.6);
        let x_ticks = k + 1;
        if self.log {
            let mut chart = box_builder(&body)
                .build_cartesian_2d(x_range, (self.y.0..self.y.1).log_scale())
                .map_err(de)?;
            chart
                .configure_mesh()
                .max_light_lines(4)
                .light_line_style(BLACK.mix(0.05))
                .bold_line_style(BLACK.mix(0.15))
                .disable_x_mesh()
                .x_labels(x_ticks)
                .x_desc(x_desc.clone())
                .y_desc("solve time [s]")
                .x_label_formatter(&fmt_x)
                .y_label_formatter(&|v: &f64| sci_label(*v))
                .axis_desc_style(text(19.0))
                .label_style(text(15.0))
                .draw()
                .map_err(de)?;
            draw_boxes(&mut chart, self)
        } else {
            let mut chart: ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>> =
                box_builder(&body)
                    .build_cartesian_2d(x_range, self.y.0..self.y.1)
                    .map_err(de)?;
            chart
                .configure_mesh()
                .max_light_lines(4)
                .light_line_style(BLACK.mix(0.05))
                .bold_line_style(BLACK.mix(0.15))
                .disable_x_mesh()
                .x_labels(x_ticks)
                .x_desc(x_desc.clone())
                .y_desc("solve time [s]")
                .x_label_formatter(&fmt_x)
                .y_label_formatter(&|v: &f64| if *v == 0.0 { "0".into() } else { sci_label(*v) })
                .axis_desc_style(text(19.0))
                .label_style(text(15.0))
                .draw()
                .map_err(de)?;
            draw_boxes(&mut chart, self)
        }
    }
}

/// Fig. 7: box plot of solve times (seconds) per swarm size. `groups` holds
/// `(n, solve times)`, drawn left to right in the given order: blue box from
/// the first to the third quartile, red median, dashed whiskers to the most
/// extreme value within 1.5 IQR, red '+' outliers (thinned to one per pixel
/// row band), and the mean as a green diamond. The y axis is logarithmic
/// when the data span more than two decades (then non-positive values are
/// left out), linear from 0 otherwise. Non-finite values are ignored.
/// Writes `<out_stem>.png` and `<out_stem>.svg` and returns their paths.
pub fn plot_solve_time_boxes(
    groups: &[(usize, Vec<f64>)],
    out_stem: &Path,
    title: &str,
) -> Result<Vec<PathBuf>, PlotError> {
    if groups.is_empty() {
        return Err(PlotError::data(out_stem, "no groups to plot"));
    }
    let all = || {
        groups
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .filter(|x| x.is_finite())
    };
    let min_pos = all().filter(|&x| x > 0.0).fold(f64::INFINITY, f64::min);
    let max = all().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return Err(PlotError::data(
            out_stem,
            "no finite solve time in any group",
        ));
    }
    let log = min_pos.is_finite() && max / min_pos > 100.0;
    let boxes: Vec<Option<BoxStats>> = groups.iter().map(|(n, v)| box_stats(*n, v, log)).collect();
    // The top quarter of the axis is kept free for the legend.
    let y = if log {
        let (l0, l1) = (min_pos.log10(), max.log10());
        let lo = 10f64.powf(l0.floor());
        let hi = 10f64.powf(l1 + ((l1 - l0) / 3.0).max(0.5));
        (lo, if hi > lo { hi } else { lo * 10.0 })
    } else {
        let min = all().fold(f64::INFINITY, f64::min).min(0.0);
        let hi = if max > min {
            min + (max - min) * 1.33
        } else {
            min + 1.0
        };
        (min, hi)
    };
    let fig = BoxFigure {
        title: title.to_string(),
        labels: boxes
            .iter()
            .zip(groups)
            .map(|(b, (n, _))| b.as_ref().map_or(*n, |b| b.n))
            .collect(),
        boxes,
        log,
        y,
    };
    write_figure(&fig, out_stem)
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
                    let _ = std::fs::remove_file(with_suffix(stem, ext));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_indices_bounds() {
        assert!(sample_indices(0, 10).is_empty());
        assert_eq!(sample_indices(1, 10), vec![0]);
        assert_eq!(sample_indices(5, 10), vec![0, 1, 2, 3, 4]);
        let v = sample_indices(10_001, 500);
        assert!(v.len() <= 500, "{}", v.len());
        assert_eq!(v[0], 0);
        assert_eq!(*v.last().unwrap(), 10_000);
    }

    #[test]
    fn quartiles_and_whiskers() {
        let mut v: Vec<f64> = (1..=9).map(f64::from).collect();
        v.push(100.0);
        let b = box_stats(5, &v, true).unwrap();
        assert_eq!(b.median, 5.5);
        assert_eq!(b.q1, 3.25);
        assert_eq!(b.q3, 7.75);
        assert_eq!(b.hi, 9.0);
        assert_eq!(b.outliers, vec![100.0]);
        assert!(box_stats(5, &[f64::NAN, 0.0], true).is_none());
    }

    #[test]
    fn sci_labels() {
        assert_eq!(sci_label(1e-3), "10⁻³");
        assert_eq!(sci_label(2e-4), "2·10⁻⁴");
        assert_eq!(sci_label(10.0), "10¹");
    }

    /// The embedded font parses, and a title-only chart drawn with it puts
    /// dark pixels in the title region (and none elsewhere).
    #[test]
    fn embedded_font_draws_glyphs() {
        ensure_font().unwrap();
        let (w, h) = (400u32, 200u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            root.titled("Title μp", text(30.0)).unwrap();
            root.present().unwrap();
        }
        let dark = |x: u32, y: u32| {
            let i = ((y * w + x) * 3) as usize;
            buf[i] < 100 && buf[i + 1] < 100 && buf[i + 2] < 100
        };
        let top = (0..40)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| dark(x, y))
            .count();
        let rest = (60..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| dark(x, y))
            .count();
        assert!(top > 100, "only {top} dark pixels in the title region");
        assert_eq!(rest, 0);
    }
}
