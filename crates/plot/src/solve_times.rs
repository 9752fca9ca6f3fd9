//! Fig. 7: box plots of the solve times per swarm size.

use crate::draw::*;
use crate::PlotError;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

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
    draw_legend(chart, SeriesLabelPosition::UpperLeft, 12)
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
            let fmt_y = |v: &f64| sci_label(*v);
            box_axes(&mut chart, x_ticks, &x_desc, &fmt_x, &fmt_y)?;
            draw_boxes(&mut chart, self)
        } else {
            let mut chart: ChartContext<DB, Cartesian2d<RangedCoordf64, RangedCoordf64>> =
                box_builder(&body)
                    .build_cartesian_2d(x_range, self.y.0..self.y.1)
                    .map_err(de)?;
            let fmt_y = |v: &f64| if *v == 0.0 { "0".into() } else { sci_label(*v) };
            box_axes(&mut chart, x_ticks, &x_desc, &fmt_x, &fmt_y)?;
            draw_boxes(&mut chart, self)
        }
    }
}

/// The axes of the box plot, on a linear or a logarithmic y axis: one tick
/// per box (`x_ticks`, labelled by `fmt_x`), y labels by `fmt_y`.
fn box_axes<DB: DrawingBackend, Y: Ranged<ValueType = f64> + ValueFormatter<f64>>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
    x_ticks: usize,
    x_desc: &str,
    fmt_x: &dyn Fn(&f64) -> String,
    fmt_y: &dyn Fn(&f64) -> String,
) -> Result<(), String> {
    axes_style(&mut chart.configure_mesh(), 0.05, 0.15)
        .disable_x_mesh()
        .x_labels(x_ticks)
        .x_desc(x_desc)
        .y_desc("solve time [s]")
        .x_label_formatter(fmt_x)
        .y_label_formatter(fmt_y)
        .draw()
        .map_err(de)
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
