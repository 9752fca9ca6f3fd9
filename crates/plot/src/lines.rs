//! Line charts of a study's summary figures: one line per variant against
//! a numeric x (e.g. the packing error μδ against the swarm size n).

use crate::draw::{
    axes_style, de, draw_legend, legend_line, num, text, write_figure, Figure, AGENT_COLORS,
};
use crate::PlotError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One line of a [`plot_lines`] chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    /// Legend label.
    pub label: String,
    /// `(x, y)` points, drawn in the given order; non-finite ones are left out.
    pub points: Vec<(f64, f64)>,
}

struct LineFigure<'a> {
    lines: &'a [Line],
    refs: &'a [(f64, String)],
    x_label: &'a str,
    y_label: &'a str,
    title: &'a str,
    x: (f64, f64),
    y: (f64, f64),
}

impl Figure for LineFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1000, 640)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let mut chart = ChartBuilder::on(root)
            .caption(self.title, text(20.0))
            .margin(15)
            .margin_right(30)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)
            .map_err(de)?;
        axes_style(&mut chart.configure_mesh(), 0.05, 0.15)
            .x_label_formatter(&num)
            .y_label_formatter(&num)
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .draw()
            .map_err(de)?;
        for (y, label) in self.refs {
            let c = RGBColor(0, 150, 40).mix(0.8);
            chart
                .draw_series(DashedLineSeries::new(
                    [(self.x.0, *y), (self.x.1, *y)],
                    8,
                    5,
                    c.stroke_width(2),
                ))
                .map_err(de)?
                .label(label.clone())
                .legend(legend_line(c, 2));
        }
        for (k, line) in self.lines.iter().enumerate() {
            let c = AGENT_COLORS[k % AGENT_COLORS.len()].mix(1.0);
            let pts: Vec<(f64, f64)> = finite(&line.points).collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(3)))
                .map_err(de)?
                .label(line.label.clone())
                .legend(legend_line(c, 3));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))
                .map_err(de)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)
    }
}

fn finite(points: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + '_ {
    points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

/// A line chart: `lines` (one colour each, with markers at the points) and
/// dashed green horizontal reference lines `refs` `(y, label)`. The y axis
/// starts at 0 (or below, for negative data) and leaves the top third free
/// for the legend. Writes `<out_stem>.png` and `<out_stem>.svg`.
pub fn plot_lines(
    lines: &[Line],
    refs: &[(f64, String)],
    x_label: &str,
    y_label: &str,
    title: &str,
    out_stem: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    let pts = || lines.iter().flat_map(|l| finite(&l.points));
    if pts().next().is_none() {
        return Err(PlotError::data(out_stem, "no finite point to plot"));
    }
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut y0, mut y1) = (0.0f64, f64::NEG_INFINITY);
    for (x, y) in pts() {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    for (y, _) in refs.iter().filter(|(y, _)| y.is_finite()) {
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let pad = if x1 > x0 { 0.04 * (x1 - x0) } else { 1.0 };
    let span = if y1 > y0 { y1 - y0 } else { 1.0 };
    let fig = LineFigure {
        lines,
        refs,
        x_label,
        y_label,
        title,
        x: (x0 - pad, x1 + pad),
        y: (y0, y0 + 1.5 * span),
    };
    write_figure(&fig, out_stem)
}
