//! `swarm experiment scaling`: dSMPC solve time against swarm size (paper Fig. 7).
//!
//! n = 10, 20, ..., 150, `--seeds` runs each. Writes into `--out DIR`:
//!
//! | file | content |
//! |---|---|
//! | `runs/n{n}-seed{S}/` | one run directory per run |
//! | `scaling_runs.csv` | one row per run: n, seed and the `summary.json` keys |
//! | `scaling.csv` | one row per n: solve time mean/p50/p99/max over all solves of all runs of that n (from each run's `trajectory.bin`), mean μa, μp, μδ, wall time per step |
//! | `scaling.md` | the table, the ratio mean(largest n)/mean(smallest n) next to the paper's growth, the settings, the machine and the command |
//! | `fig7_solve_times` (`.png`, `.svg`) | box plot per n of at most ~20 000 solve times subsampled evenly from all that n's solves |

use crate::packing;
use crate::report;
use crate::runner::{self, Control, Job, Planned, RunSettings};
use crate::util::{self, g, go, mean};
use crate::{figures, ExperimentError};
use std::fmt::Write as _;
use std::path::PathBuf;
use swarm_config::Strategy;
use swarm_output::{Summary, Trajectory};

/// Most solve times per n kept for the box plot.
pub const BOX_SAMPLES: usize = 20_000;

/// The paper's Fig. 7 values: mean solve time over all n (s), and at n = 150 (s).
pub const PAPER_MEAN_ALL: f64 = 8.36e-4;
/// See [`PAPER_MEAN_ALL`].
pub const PAPER_MEAN_150: f64 = 1.2e-3;

/// Flags of `swarm experiment scaling`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct ScalingArgs {
    /// Output directory (run directories go to DIR/runs/).
    #[arg(long, default_value = "results/scaling")]
    pub out: PathBuf,
    /// Comma-separated swarm sizes.
    #[arg(
        long,
        default_value = "10,20,30,40,50,60,70,80,90,100,110,120,130,140,150"
    )]
    pub sizes: String,
    /// Number of seeds per size (seeds 1..=K).
    #[arg(long, default_value_t = 25)]
    pub seeds: usize,
    /// Simulated time per run (s).
    #[arg(long, default_value_t = 100.0)]
    pub duration: f64,
    #[command(flatten)]
    pub runs: RunSettings,
    /// Measure inside real agent processes (`swarm run`); not available in this build.
    #[arg(long)]
    pub processes: bool,
    /// A note to print in scaling.md (e.g. why the settings are reduced).
    #[arg(long)]
    pub note: Option<String>,
    /// Do not draw the figure.
    #[arg(long)]
    pub no_figures: bool,
}

impl Default for ScalingArgs {
    /// The paper's protocol (the same values as the flags' defaults).
    fn default() -> Self {
        ScalingArgs {
            out: PathBuf::from("results/scaling"),
            sizes: "10,20,30,40,50,60,70,80,90,100,110,120,130,140,150".into(),
            seeds: 25,
            duration: 100.0,
            runs: RunSettings::default(),
            processes: false,
            note: None,
            no_figures: false,
        }
    }
}

/// Run directory name of one run.
pub fn run_name(n: usize, seed: u64) -> String {
    format!("n{n}-seed{seed}")
}

/// Solve-time statistics of one size over all its runs' solves.
#[derive(Clone, Debug, PartialEq)]
pub struct SizeStats {
    /// Swarm size.
    pub n: usize,
    /// Runs.
    pub runs: usize,
    /// Solves counted (finite entries of the trajectories' solve times).
    pub solves: usize,
    /// Mean solve time (s).
    pub mean: f64,
    /// Median (nearest rank).
    pub p50: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// Maximum.
    pub max: f64,
    /// Evenly spaced subsample for the box plot (at most [`BOX_SAMPLES`]).
    pub sample: Vec<f64>,
}

/// Nearest-rank quantile of `v` (reorders it); `v` must not be empty.
fn rank(v: &mut [f32], q: f64) -> f64 {
    let n = v.len();
    let k = ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
    let (_, x, _) = v.select_nth_unstable_by(k, f32::total_cmp);
    f64::from(*x)
}

/// Statistics of all solves of the given run directories.
pub fn size_stats(n: usize, dirs: &[PathBuf]) -> Result<SizeStats, ExperimentError> {
    let mut all: Vec<f32> = Vec::new();
    for d in dirs {
        let path = d.join("trajectory.bin");
        let t = Trajectory::read(&path)
            .map_err(|e| ExperimentError::Failed(format!("{}: {e}", path.display())))?;
        all.extend(t.solve_times.iter().copied().filter(|x| x.is_finite()));
    }
    if all.is_empty() {
        return Ok(SizeStats {
            n,
            runs: dirs.len(),
            solves: 0,
            mean: f64::NAN,
            p50: f64::NAN,
            p99: f64::NAN,
            max: f64::NAN,
            sample: Vec::new(),
        });
    }
    let stride = all.len().div_ceil(BOX_SAMPLES);
    let sample: Vec<f64> = all.iter().step_by(stride).map(|&x| f64::from(x)).collect();
    let mean = all.iter().map(|&x| f64::from(x)).sum::<f64>() / all.len() as f64;
    let max = all.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let p50 = rank(&mut all, 0.5);
    let p99 = rank(&mut all, 0.99);
    Ok(SizeStats {
        n,
        runs: dirs.len(),
        solves: all.len(),
        mean,
        p50,
        p99,
        max: f64::from(max),
        sample,
    })
}

struct Plan {
    sizes: Vec<usize>,
    planned: Vec<Planned>,
    workers: usize,
}

fn plan(args: &ScalingArgs) -> Result<Plan, ExperimentError> {
    util::check_seeds(args.seeds)?;
    util::check_duration(args.duration)?;
    // Real processes compete for the cores: one swarm at a time.
    let workers = if args.processes {
        1
    } else {
        util::resolve_jobs(args.runs.jobs)?
    };
    let sizes = util::parse_sizes(&args.sizes)?;
    let base = util::base_config(&args.runs.set)?;
    let mut jobs = Vec::new();
    // Seed-major order: an interrupted study has whole seeds of every size
    // (re-run with a smaller --seeds to report those), and the workers mix
    // small and large swarms.
    for seed in 1..=args.seeds as u64 {
        for &n in &sizes {
            let cfg =
                util::run_config(&base, n, seed, args.duration, Strategy::Dsmpc).map_err(|e| {
                    match e {
                        ExperimentError::Invalid(m) => {
                            ExperimentError::Invalid(format!("--sizes {n}: {m}"))
                        }
                        other => other,
                    }
                })?;
            jobs.push(Job {
                name: if args.processes {
                    format!("{}-processes", run_name(n, seed))
                } else {
                    run_name(n, seed)
                },
                cfg,
                processes: args.processes,
            });
        }
    }
    let planned = runner::prepare(&args.out, jobs)?;
    Ok(Plan {
        sizes,
        planned,
        workers,
    })
}

/// Run the study under the given control (stop flag, progress, step hook;
/// the `swarm experiment` commands pass [`Control::interactive`]).
pub fn run(args: &ScalingArgs, ctl: &Control) -> Result<(), ExperimentError> {
    let plan = plan(args)?;
    let (stats, summaries) = runner::execute_and_read(&plan.planned, plan.workers, ctl)?;
    let out = &args.out;

    let mut order: Vec<usize> = (0..plan.planned.len()).collect();
    order.sort_by_key(|&i| (plan.planned[i].job.cfg.agents, plan.planned[i].job.cfg.seed));
    let rows: Vec<(Vec<String>, &Summary)> = order
        .iter()
        .map(|&i| {
            let c = &plan.planned[i].job.cfg;
            (
                vec![c.agents.to_string(), c.seed.to_string()],
                &summaries[i],
            )
        })
        .collect();
    util::write_atomic(
        &out.join("scaling_runs.csv"),
        &util::runs_csv(&["n", "seed"], &rows),
    )?;

    let mut per: Vec<(SizeStats, Vec<&Summary>)> = Vec::new();
    for &n in &plan.sizes {
        let (dirs, sums): (Vec<PathBuf>, Vec<&Summary>) = plan
            .planned
            .iter()
            .zip(&summaries)
            .filter(|(p, _)| p.job.cfg.agents == n)
            .map(|(p, s)| (p.dir.clone(), s))
            .unzip();
        per.push((size_stats(n, &dirs)?, sums));
    }

    let mut csv = String::from(
        "n,runs,solves,solve_time_mean_s,solve_time_p50_s,solve_time_p99_s,solve_time_max_s,\
         mu_a_mean,mu_p_mean,mu_delta_mean,mu_delta_time_mean,runs_aggregated,time_to_aggregate_mean_s,\
         collisions,infeasible_solves,wall_time_per_step_s,mu_delta_max,runs_mu_delta_over_0.25,\
         nn_distance_median_over_dbar,min_distance_m\n",
    );
    for (st, sums) in &per {
        let tta: Vec<f64> = sums.iter().filter_map(|s| s.time_to_aggregate_s).collect();
        let cell = packing::cell(sums);
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            st.n,
            st.runs,
            st.solves,
            st.mean,
            st.p50,
            st.p99,
            st.max,
            util::csv_opt(mean(sums.iter().map(|s| s.mu_a))),
            util::csv_opt(mean(sums.iter().map(|s| s.mu_p))),
            util::csv_opt(mean(sums.iter().filter_map(|s| s.mu_delta))),
            util::csv_opt(mean(sums.iter().filter_map(|s| s.mu_delta_time_mean))),
            tta.len(),
            util::csv_opt(mean(tta.iter().copied())),
            sums.iter().map(|s| s.collisions).sum::<u64>(),
            sums.iter().map(|s| s.infeasible_solves).sum::<u64>(),
            util::csv_opt(mean(sums.iter().map(|s| s.wall_time_per_step_s))),
            util::csv_opt(cell.mu_delta_max),
            over_quarter(sums),
            util::csv_opt(cell.nn_over_dbar),
            cell.min_distance,
        );
    }
    util::write_atomic(&out.join("scaling.csv"), &csv)?;

    let (fig_lines, fig_err) = if args.no_figures {
        report::not_drawn("figure")
    } else {
        let groups: Vec<(usize, Vec<f64>)> =
            per.iter().map(|(s, _)| (s.n, s.sample.clone())).collect();
        figures::scaling_figure(out, &groups)
    };

    let md = markdown(args, &plan, &per, &summaries, &stats, &fig_lines);
    report::finish(out, "scaling.md", &md, fig_err, "the figure")
}

/// Final μδ above which a run counts as badly packed (issue bar: none).
const MU_DELTA_BAD: f64 = 0.25;

/// Runs of one size whose final μδ exceeds [`MU_DELTA_BAD`].
fn over_quarter(sums: &[&Summary]) -> usize {
    sums.iter()
        .filter(|s| s.mu_delta.is_some_and(|d| d > MU_DELTA_BAD))
        .count()
}

/// The packed structure at the end, per size: how close to the optimum
/// (μδ), how evenly spaced (median nearest-neighbour distance over dbar),
/// how close any pair came.
fn packing_table(md: &mut String, per: &[(SizeStats, Vec<&Summary>)]) {
    md.push_str(
        "Packing at the end (μδ = |μp - μp_opt| / μp_opt; NN = each run's median \
         nearest-neighbour distance over dbar, averaged over runs):\n\n",
    );
    md.push_str(
        "| n | μδ mean | μδ max | runs μδ > 0.25 | μp mean | NN / dbar | min distance (m) |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|\n");
    for (st, sums) in per {
        let c = packing::cell(sums);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            st.n,
            go(c.mu_delta_mean),
            go(c.mu_delta_max),
            over_quarter(sums),
            go(c.mu_p_mean),
            go(c.nn_over_dbar),
            g(c.min_distance),
        );
    }
    md.push('\n');
}

fn markdown(
    args: &ScalingArgs,
    plan: &Plan,
    per: &[(SizeStats, Vec<&Summary>)],
    all: &[Summary],
    stats: &runner::ExecStats,
    fig_lines: &[String],
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Scaling — dSMPC local solve time against swarm size (paper Fig. 7)\n"
    );
    let _ = writeln!(
        md,
        "{} seed(s) per n, {} s per run. Solve-time statistics are over every local solve of every \
         run of that n (read from the runs' `trajectory.bin`); p50/p99 are nearest-rank.\n",
        args.seeds,
        args.duration
    );
    md.push_str("| n | runs | solves | mean solve (s) | p50 (s) | p99 (s) | max (s) | μa (end) | μp (end) | μδ (end) | μδ (time-mean) | time to μa = 1 (s) | collisions | wall time per step (s) |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (st, sums) in per {
        let tta: Vec<Option<f64>> = sums.iter().map(|s| s.time_to_aggregate_s).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            st.n,
            st.runs,
            st.solves,
            g(st.mean),
            g(st.p50),
            g(st.p99),
            g(st.max),
            go(mean(sums.iter().map(|s| s.mu_a))),
            go(mean(sums.iter().map(|s| s.mu_p))),
            go(mean(sums.iter().filter_map(|s| s.mu_delta))),
            go(mean(sums.iter().filter_map(|s| s.mu_delta_time_mean))),
            util::time_to_aggregate_cell(&tta),
            sums.iter().map(|s| s.collisions).sum::<u64>(),
            go(mean(sums.iter().map(|s| s.wall_time_per_step_s))),
        );
    }
    md.push('\n');
    packing_table(&mut md, per);
    let smallest = per.iter().min_by_key(|(s, _)| s.n);
    let largest = per.iter().max_by_key(|(s, _)| s.n);
    if let (Some((a, _)), Some((b, _))) = (smallest, largest) {
        if a.n != b.n && a.mean > 0.0 {
            let ratio = b.mean / a.mean;
            let _ = writeln!(
                md,
                "**Growth: mean solve time at n = {} / at n = {} = {}** (goal <= 2). \
                 {}",
                b.n,
                a.n,
                g(ratio),
                if ratio <= 2.0 {
                    "Goal met."
                } else {
                    "Goal NOT met."
                }
            );
        }
    }
    let total_solves: usize = per.iter().map(|(s, _)| s.solves).sum();
    let overall = per
        .iter()
        .map(|(s, _)| s.mean * s.solves as f64)
        .sum::<f64>()
        / total_solves.max(1) as f64;
    let _ = writeln!(
        md,
        "\nMean over all solves of all sizes: {} s. Paper (25 runs per n, its own machine): \
         {} s overall, {} s at n = 150, growing about 3x from n = 10 to 150.\n",
        g(overall),
        g(PAPER_MEAN_ALL),
        g(PAPER_MEAN_150)
    );
    let refs: Vec<&Summary> = all.iter().collect();
    let _ = writeln!(
        md,
        "Packing references: {}.\n",
        report::mu_p_opt_line(&refs)
    );
    let bad: Vec<String> = per
        .iter()
        .flat_map(|(_, sums)| sums.iter())
        .filter(|s| s.mu_a < 1.0 || s.collisions > 0)
        .map(|s| {
            format!(
                "`{}` (μa {}, {} collision steps)",
                run_name(s.n_agents, s.seed),
                g(s.mu_a),
                s.collisions
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "Runs with μa < 1 at the end or any collision: {}.\n",
        if bad.is_empty() {
            "none".to_string()
        } else {
            bad.join(", ")
        }
    );
    md.push_str("## Settings\n\n");
    let full = args.seeds == 25
        && args.duration == 100.0
        && plan.sizes == (1..=15).map(|k| k * 10).collect::<Vec<_>>();
    let _ = writeln!(
        md,
        "- sizes {:?}, seeds 1..={}, {} s per run, dSMPC{}",
        plan.sizes,
        args.seeds,
        args.duration,
        if full {
            " (the paper's protocol)"
        } else {
            " — **reduced settings, not the paper's protocol** (n = 10..150, 25 seeds, 100 s)"
        }
    );
    report::push_overrides(&mut md, &args.runs.set, args.note.as_deref());
    let _ = writeln!(
        md,
        "- solve time measured around the solver call {}, {} run(s) in parallel on {} core(s)",
        if plan.planned.iter().any(|p| p.job.processes) {
            "inside the agent processes of real `swarm run` swarms (lockstep)"
        } else {
            "in the single-process simulation"
        },
        plan.workers,
        util::nproc()
    );
    report::push_compute(&mut md, all, stats, None, "reused");
    report::push_provenance(
        &mut md,
        "Per-size values: `scaling.csv`; per run: `scaling_runs.csv`.",
        fig_lines,
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_flags() {
        util::assert_defaults_match_flags::<ScalingArgs>();
    }

    #[test]
    fn nearest_rank() {
        let mut v: Vec<f32> = (1..=100).map(|x| x as f32).collect();
        assert_eq!(rank(&mut v, 0.5), 50.0);
        assert_eq!(rank(&mut v, 0.99), 99.0);
    }

    #[test]
    fn processes_runs_are_kept_apart_and_sequential() {
        let a = ScalingArgs {
            processes: true,
            sizes: "4".into(),
            seeds: 1,
            out: std::env::temp_dir().join("swarm-exp-processes-plan"),
            ..Default::default()
        };
        let p = plan(&a).unwrap();
        assert_eq!(p.workers, 1);
        assert!(p
            .planned
            .iter()
            .all(|j| j.job.processes && j.job.name.ends_with("-processes")));
        assert!(!a.out.exists(), "planning writes nothing");
    }
}
