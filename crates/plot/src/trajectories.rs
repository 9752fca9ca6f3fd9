//! Fig. 4: the swarm's trajectories, planar and 3-D.

use crate::draw::*;
use crate::PlotError;
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use swarm_output::Trajectory;

/// Most points drawn per agent in a trajectory figure.
const MAX_TRAJ_POINTS: usize = 500;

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

        // (a) planar view, equal axes.
        let mut chart = ChartBuilder::on(&left)
            .caption("(a) planar view", text(20.0))
            .margin(15)
            .x_label_area_size(48)
            .y_label_area_size(62)
            .build_cartesian_2d((cx - h)..(cx + h), (cy - h)..(cy + h))
            .map_err(de)?;
        axes_style(&mut chart.configure_mesh(), 0.04, 0.12)
            .x_label_formatter(&num)
            .y_label_formatter(&num)
            .x_desc("x [m]")
            .y_desc("y [m]")
            .draw()
            .map_err(de)?;
        self.draw_swarm(&mut chart, |q| (q.0, q.1), true)?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, 10)?;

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
        self.draw_swarm(&mut chart, |q| (q.0, q.2, -q.1), false)?;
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

impl TrajFigure {
    /// The agents' paths (one colour each), their starts (black circles) and
    /// their ends (blue stars), placed on the chart by `at`; with `legend`,
    /// the starts and ends get legend entries. Large swarms get lighter lines
    /// and smaller markers.
    fn draw_swarm<'a, DB, CT, C>(
        &self,
        chart: &mut ChartContext<'a, DB, CT>,
        at: impl Fn(&(f64, f64, f64)) -> C,
        legend: bool,
    ) -> Result<(), String>
    where
        DB: DrawingBackend + 'a,
        CT: CoordTranslate<From = C>,
        C: Clone + 'static,
    {
        let big = self.paths.len() > 60;
        let (lw, r_star, r_circ) = if big { (1, 6.0, 4) } else { (2, 8.0, 5) };
        for (i, p) in self.paths.iter().enumerate() {
            let c = AGENT_COLORS[i % AGENT_COLORS.len()];
            chart
                .draw_series(LineSeries::new(p.iter().map(&at), c.stroke_width(lw)))
                .map_err(de)?;
        }
        let starts = self.paths.iter().filter_map(|p| p.first());
        let ends = self.paths.iter().filter_map(|p| p.last());
        let s = chart
            .draw_series(starts.map(|q| Circle::new(at(q), r_circ, BLACK.stroke_width(2))))
            .map_err(de)?;
        if legend {
            s.label("start")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.stroke_width(2)));
        }
        let e = chart
            .draw_series(ends.map(|q| Marker::new(at(q), Shape::Star, r_star, C_STAR)))
            .map_err(de)?;
        if legend {
            e.label("end")
                .legend(|(x, y)| Marker::new((x + 10, y), Shape::Star, 8.0, C_STAR));
        }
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
