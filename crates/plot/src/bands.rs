//! Figs. 3, 5 and 6: the metric bands of μa(t) and μp(t) over a set of runs.

use crate::draw::*;
use crate::{PlotError, Series};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Most points drawn per line of a metric figure.
const MAX_METRIC_POINTS: usize = 2000;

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
    axes_style(&mut chart.configure_mesh(), 0.05, 0.15)
        .x_label_formatter(&num)
        .y_label_formatter(&num)
        .x_desc("t [s]")
        .y_desc(p.y_desc)
        .draw()
        .map_err(de)?;

    if let Some(f) = p.faint {
        if f.runs > 1 {
            min_max(&mut chart, f, C_RED.mix(0.22))?;
        }
        mean(&mut chart, f, C_BLUE.mix(0.28))?;
    }
    let b = p.band;
    if b.runs > 1 {
        let mut poly = finite_xy(&b.t, &b.max);
        poly.extend(finite_xy(&b.t, &b.min).into_iter().rev());
        let fill = C_RED.mix(0.10);
        chart
            .draw_series(std::iter::once(Polygon::new(poly, fill.filled())))
            .map_err(de)?;
        min_max(&mut chart, b, C_RED.to_rgba())?;
    }
    if let Some((y, lbl)) = &p.target {
        let g = C_GREEN.to_rgba();
        keyed(
            line(&mut chart, vec![(0.0, *y), (p.t_max, *y)], g, 2)?,
            lbl.clone(),
            g,
        );
    }
    if b.runs > 1 {
        let k = BLACK.to_rgba();
        let median = line(&mut chart, finite_xy(&b.t, &b.median), k, 1)?;
        keyed(median, format!("{}: median run", b.label), k);
    }
    mean(&mut chart, b, C_BLUE.to_rgba())?;
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight, 12)
}

/// A band's min and max lines, 1 px, with one legend entry.
fn min_max<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, DB>,
    b: &Band,
    color: RGBAColor,
) -> Result<(), String> {
    line(chart, finite_xy(&b.t, &b.min), color, 1)?;
    let max = line(chart, finite_xy(&b.t, &b.max), color, 1)?;
    keyed(max, format!("{}: min / max", b.label), color);
    Ok(())
}

/// A band's mean, 2 px, labelled with the number of runs it is the mean of.
fn mean<DB: DrawingBackend>(
    chart: &mut Chart2d<'_, DB>,
    b: &Band,
    color: RGBAColor,
) -> Result<(), String> {
    let label = if b.runs > 1 {
        format!("{}: mean of {} runs", b.label, b.runs)
    } else {
        b.label.clone()
    };
    keyed(
        line(chart, finite_xy(&b.t, &b.mean), color, 2)?,
        label,
        color,
    );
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
