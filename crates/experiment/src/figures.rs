//! Every call into `swarm-plot` made by the studies (one place to adapt).
//!
//! Each function returns the Markdown lines that describe what it drew and
//! the first error, if any (the tables are written either way).

use std::path::{Path, PathBuf};
use swarm_config::Strategy;
use swarm_output::{Summary, Trajectory};
use swarm_plot::{
    plot_metric_bands, plot_solve_time_boxes, plot_trajectories, series_from_run, Series,
};

use crate::table2::display_name;

fn load_series(dirs: &[PathBuf]) -> Result<Vec<Series>, String> {
    dirs.iter()
        .map(|d| series_from_run(d).map_err(|e| e.to_string()))
        .collect()
}

pub(crate) fn figure_line(stem: &str, what: &str) -> String {
    format!("- `{stem}.png` / `{stem}.svg`: {what}\n\n  ![{stem}]({stem}.png)")
}

/// Figs. 3-6 of the paper for the strategies that ran: `groups` holds each
/// strategy's run directories and summaries.
pub fn table2_figures(
    out: &Path,
    groups: &[(Strategy, Vec<PathBuf>, Vec<&Summary>)],
) -> (Vec<String>, Option<String>) {
    let mut lines = Vec::new();
    let mut err: Option<String> = None;
    let note = |e: String, err: &mut Option<String>| {
        if err.is_none() {
            *err = Some(e);
        }
    };
    let mu_p_opt = groups
        .iter()
        .flat_map(|(_, _, s)| s.iter())
        .find_map(|s| s.mu_p_opt);
    let find = |s: Strategy| groups.iter().find(|(t, _, _)| *t == s);

    let dsmpc_series = match find(Strategy::Dsmpc) {
        Some((_, dirs, _)) => match load_series(dirs) {
            Ok(v) => Some(v),
            Err(e) => {
                note(e, &mut err);
                None
            }
        },
        None => None,
    };

    if let (Some((_, dirs, sums)), Some(series)) = (find(Strategy::Dsmpc), &dsmpc_series) {
        let stem = "fig3_dsmpc";
        let title = format!(
            "dSMPC: μa and μp over {} runs (n = {})",
            series.len(),
            sums.first().map(|s| s.n_agents).unwrap_or(0)
        );
        match plot_metric_bands(series, None, mu_p_opt, &title, &out.join(stem)) {
            Ok(_) => lines.push(figure_line(
                stem,
                "Fig. 3, dSMPC μa(t) and μp(t): mean, min–max band and median run over the seeds, μp_opt in green",
            )),
            Err(e) => note(e.to_string(), &mut err),
        }
        // Fig. 4: the median run by final μp (lower median).
        let mut order: Vec<usize> = (0..sums.len()).collect();
        order.sort_by(|&a, &b| sums[a].mu_p.total_cmp(&sums[b].mu_p));
        if let Some(&m) = order.get((order.len().max(1) - 1) / 2) {
            let stem = "fig4_trajectories";
            let tpath = dirs[m].join("trajectory.bin");
            let r = Trajectory::read(&tpath)
                .map_err(|e| e.to_string())
                .and_then(|t| {
                    let title = format!(
                        "dSMPC trajectories, median run by final μp (seed {}, μp = {:.4})",
                        sums[m].seed, sums[m].mu_p
                    );
                    plot_trajectories(&t, &out.join(stem), &title).map_err(|e| e.to_string())
                });
            match r {
                Ok(_) => lines.push(figure_line(
                    stem,
                    &format!(
                        "Fig. 4, trajectories of the median dSMPC run by final μp (seed {}): planar and 3-D views",
                        sums[m].seed
                    ),
                )),
                Err(e) => note(e, &mut err),
            }
        }
    }

    for (s, stem, fig) in [
        (Strategy::Csmpc, "fig5_csmpc", "Fig. 5"),
        (Strategy::Dclf, "fig6_dclf", "Fig. 6"),
    ] {
        let Some((_, dirs, _)) = find(s) else {
            continue;
        };
        let series = match load_series(dirs) {
            Ok(v) => v,
            Err(e) => {
                note(e, &mut err);
                continue;
            }
        };
        let title = format!(
            "{}: μa and μp over {} runs{}",
            display_name(s),
            series.len(),
            if dsmpc_series.is_some() {
                " (dSMPC faint)"
            } else {
                ""
            }
        );
        match plot_metric_bands(
            &series,
            dsmpc_series.as_deref(),
            mu_p_opt,
            &title,
            &out.join(stem),
        ) {
            Ok(_) => lines.push(figure_line(
                stem,
                &format!(
                    "{fig}, {} μa(t) and μp(t) bands{}",
                    display_name(s),
                    if dsmpc_series.is_some() {
                        ", dSMPC drawn faintly behind"
                    } else {
                        ""
                    }
                ),
            )),
            Err(e) => note(e.to_string(), &mut err),
        }
    }
    (lines, err)
}

/// Fig. 7: solve-time box plot per swarm size.
pub fn scaling_figure(out: &Path, groups: &[(usize, Vec<f64>)]) -> (Vec<String>, Option<String>) {
    let stem = "fig7_solve_times";
    match plot_solve_time_boxes(groups, &out.join(stem), "dSMPC local solve time per swarm size n") {
        Ok(_) => (
            vec![figure_line(
                stem,
                "Fig. 7, box plot of the dSMPC solve times per n (subsample of at most 20 000 solves per n)",
            )],
            None,
        ),
        Err(e) => (Vec::new(), Some(e.to_string())),
    }
}

/// μa/μp bands of each ablation variant (baseline drawn faintly behind).
pub fn ablation_figures(
    out: &Path,
    variants: &[(String, Vec<PathBuf>)],
    mu_p_opt: Option<f64>,
) -> (Vec<String>, Option<String>) {
    variant_bands(out, "ablation", "dSMPC ablation", variants, mu_p_opt)
}

/// The robustness study's μa/μp bands, one figure per variant
/// (`robustness_{variant}`), the baseline faint behind the others.
pub fn robustness_figures(
    out: &Path,
    variants: &[(String, Vec<PathBuf>)],
    mu_p_opt: Option<f64>,
) -> (Vec<String>, Option<String>) {
    variant_bands(out, "robustness", "dSMPC robustness", variants, mu_p_opt)
}

/// μa/μp bands per variant, files `{prefix}_{variant}`.
fn variant_bands(
    out: &Path,
    prefix: &str,
    study: &str,
    variants: &[(String, Vec<PathBuf>)],
    mu_p_opt: Option<f64>,
) -> (Vec<String>, Option<String>) {
    let mut lines = Vec::new();
    let mut err = None;
    let relabel = |mut v: Vec<Series>, label: &str| {
        for s in &mut v {
            s.label = label.to_string();
        }
        v
    };
    let baseline = variants
        .iter()
        .find(|(n, _)| n == "baseline")
        .and_then(|(_, d)| load_series(d).ok())
        .map(|v| relabel(v, "baseline"));
    for (name, dirs) in variants {
        let stem = format!("{prefix}_{name}");
        let r = load_series(dirs).and_then(|series| {
            let series = relabel(series, name);
            let faint = if name == "baseline" {
                None
            } else {
                baseline.as_deref()
            };
            let title = format!("{study} `{name}`: μa and μp over {} runs", series.len());
            plot_metric_bands(&series, faint, mu_p_opt, &title, &out.join(&stem))
                .map_err(|e| e.to_string())
        });
        match r {
            Ok(_) => lines.push(format!(
                "- `{stem}.png` / `{stem}.svg`: variant `{name}`{}",
                if name == "baseline" {
                    ""
                } else {
                    " (baseline faint behind)"
                }
            )),
            Err(e) => {
                if err.is_none() {
                    err = Some(e)
                }
            }
        }
    }
    (lines, err)
}
