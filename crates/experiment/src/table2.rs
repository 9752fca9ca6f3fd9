//! `swarm experiment table2`: the paper's §V protocol (Table II, Figs. 3-6).
//!
//! n = 20 agents, seeds 1..=25, 100 s at T = 0.01 s with the paper's Table I
//! parameters, for dSMPC, cSMPC and dCLF, and a fourth row ([`Row`]):
//! cSMPC with its far pairs weighted like the local controllers' far field
//! (`csmpc_far_field = local`), which compares like with like. Writes into
//! `--out DIR`:
//!
//! | file | content |
//! |---|---|
//! | `runs/{row}-seed{S}/` | one run directory per run ([`swarm_sim::run`]) |
//! | `table2_runs.csv` | one row per run: strategy, seed and the `summary.json` keys |
//! | `table2.md` | means per strategy next to the paper's values, the μp_opt reference, an account of every run that did not aggregate or collided, the machine and the command |
//! | `fig3_dsmpc`, `fig4_trajectories`, `fig5_csmpc`, `fig6_dclf` (`.png`, `.svg`) | the paper's figures, for the strategies that ran |

use crate::report;
use crate::runner::{self, Control, Job, Planned, RunSettings};
use crate::util::{self, g, go, mean};
use crate::{figures, ExperimentError};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use swarm_config::Strategy;
use swarm_output::Summary;

/// Flags of `swarm experiment table2`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Table2Args {
    /// Output directory (run directories go to DIR/runs/).
    #[arg(long, default_value = "results/table2")]
    pub out: PathBuf,
    /// Number of seeds per strategy (seeds 1..=K).
    #[arg(long, default_value_t = 25)]
    pub seeds: usize,
    /// Simulated time per run (s).
    #[arg(long, default_value_t = 100.0)]
    pub duration: f64,
    /// Comma-separated rows: dsmpc, csmpc, csmpc-local (cSMPC with the local
    /// far field's weights), dclf.
    #[arg(long, default_value = DEFAULT_ROWS)]
    pub strategies: String,
    /// Swarm size n.
    #[arg(long, default_value_t = 20)]
    pub agents: usize,
    #[command(flatten)]
    pub runs: RunSettings,
    /// Run fewer seeds for one strategy, e.g. `csmpc=5` (its seeds 1..=5);
    /// repeatable. The report says so.
    #[arg(long = "strategy-seeds", value_name = "STRATEGY=K")]
    pub strategy_seeds: Vec<String>,
    /// A note to print in table2.md (e.g. why a strategy has fewer seeds).
    #[arg(long)]
    pub note: Option<String>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
}

impl Default for Table2Args {
    /// The paper's protocol (the same values as the flags' defaults).
    fn default() -> Self {
        Table2Args {
            out: PathBuf::from("results/table2"),
            seeds: 25,
            duration: 100.0,
            strategies: DEFAULT_ROWS.into(),
            agents: 20,
            runs: RunSettings::default(),
            strategy_seeds: Vec::new(),
            note: None,
            no_figures: false,
        }
    }
}

const ROW_NAMES: &str = "dsmpc, csmpc, csmpc-local, dclf";

/// The rows `--strategies` runs by default.
pub const DEFAULT_ROWS: &str = "dsmpc,csmpc,csmpc-local,dclf";

/// One row of the table: a strategy, and for cSMPC which pair weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Row {
    /// dSMPC (the configuration's far field).
    Dsmpc,
    /// cSMPC with eq. 9 as written (`csmpc_far_field = eq9`): the paper's row.
    Csmpc,
    /// cSMPC with the local far field's weights (`csmpc_far_field = local`).
    CsmpcLocal,
    /// dCLF (the configuration's far field).
    Dclf,
}

impl Row {
    /// Every row, in table order.
    pub const ALL: [Row; 4] = [Row::Dsmpc, Row::Csmpc, Row::CsmpcLocal, Row::Dclf];

    /// The name in `--strategies` and in run directory names.
    pub fn name(self) -> &'static str {
        match self {
            Row::Dsmpc => "dsmpc",
            Row::Csmpc => "csmpc",
            Row::CsmpcLocal => "csmpc-local",
            Row::Dclf => "dclf",
        }
    }

    /// The strategy the row flies.
    pub fn strategy(self) -> Strategy {
        match self {
            Row::Dsmpc => Strategy::Dsmpc,
            Row::Csmpc | Row::CsmpcLocal => Strategy::Csmpc,
            Row::Dclf => Strategy::Dclf,
        }
    }

    /// The paper's spelling, and what the extra row is.
    pub fn display(self) -> &'static str {
        match self {
            Row::CsmpcLocal => "cSMPC, local far field",
            r => display_name(r.strategy()),
        }
    }

    /// The paper's Table II values of the row, if the paper has it.
    pub fn paper(self) -> Option<(f64, f64, f64, f64)> {
        (self != Row::CsmpcLocal).then(|| paper_values(self.strategy()))
    }

    fn parse(s: &str) -> Option<Row> {
        Row::ALL.into_iter().find(|r| r.name() == s)
    }

    fn csmpc_far_field(self) -> &'static str {
        if self == Row::CsmpcLocal {
            "local"
        } else {
            "eq9"
        }
    }
}

/// The paper's Table II row of a strategy: (μp, μδ, solve time s, μJ); μa = 1 for all.
pub fn paper_values(s: Strategy) -> (f64, f64, f64, f64) {
    match s {
        Strategy::Dsmpc => (0.4197, 0.12, 3.8e-4, 169.455),
        Strategy::Csmpc => (0.443, 0.0712, 1.0109, 166.352),
        Strategy::Dclf => (0.4, 0.1614, 1.98e-4, 174.775),
    }
}

/// The paper's spelling of a strategy.
pub fn display_name(s: Strategy) -> &'static str {
    match s {
        Strategy::Dsmpc => "dSMPC",
        Strategy::Csmpc => "cSMPC",
        Strategy::Dclf => "dCLF",
    }
}

/// Run directory name of one run.
pub fn run_name(r: Row, seed: u64) -> String {
    format!("{}-seed{seed}", r.name())
}

struct Plan {
    strategies: Vec<(Row, usize)>,
    planned: Vec<Planned>,
    workers: usize,
}

fn plan(args: &Table2Args) -> Result<Plan, ExperimentError> {
    util::check_seeds(args.seeds)?;
    util::check_duration(args.duration)?;
    let workers = util::resolve_jobs(args.runs.jobs)?;
    let names = util::split_list(&args.strategies);
    if names.is_empty() {
        return Err(ExperimentError::Invalid(format!(
            "--strategies {:?}: no strategy given (expected {ROW_NAMES})",
            args.strategies
        )));
    }
    let mut strategies: Vec<(Row, usize)> = Vec::new();
    for n in names {
        let s = Row::parse(n).ok_or_else(|| {
            ExperimentError::Invalid(format!(
                "--strategies: unknown strategy {n:?} (expected {ROW_NAMES})"
            ))
        })?;
        if strategies.iter().any(|(t, _)| *t == s) {
            return Err(ExperimentError::Invalid(format!(
                "--strategies: {n:?} is listed twice"
            )));
        }
        strategies.push((s, args.seeds));
    }
    for item in &args.strategy_seeds {
        let (n, k) = item.split_once('=').ok_or_else(|| {
            ExperimentError::Invalid(format!("--strategy-seeds {item:?}: expected STRATEGY=K"))
        })?;
        let s = Row::parse(n.trim()).ok_or_else(|| {
            ExperimentError::Invalid(format!("--strategy-seeds {item:?}: unknown strategy {n:?}"))
        })?;
        let k: usize = k.trim().parse().map_err(|_| {
            ExperimentError::Invalid(format!(
                "--strategy-seeds {item:?}: {k:?} is not a number of seeds"
            ))
        })?;
        if k == 0 {
            return Err(ExperimentError::Invalid(format!(
                "--strategy-seeds {item:?}: at least one seed is needed"
            )));
        }
        match strategies.iter_mut().find(|(t, _)| *t == s) {
            Some(e) => e.1 = k,
            None => {
                return Err(ExperimentError::Invalid(format!(
                    "--strategy-seeds {item:?}: {n} is not among --strategies"
                )))
            }
        }
    }
    if args.runs.set.iter().any(|s| {
        s.split_once('=')
            .is_some_and(|(k, _)| k.trim() == "csmpc_far_field")
    }) {
        return Err(ExperimentError::Invalid(
            "--set csmpc_far_field: the rows set it (use --strategies csmpc or csmpc-local)".into(),
        ));
    }
    let base = util::base_config(&args.runs.set)?;
    let mut jobs = Vec::new();
    for &(s, k) in &strategies {
        let mut row_base = base.clone();
        row_base
            .set("csmpc_far_field", s.csmpc_far_field())
            .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        for seed in 1..=k as u64 {
            let cfg = util::run_config(&row_base, args.agents, seed, args.duration, s.strategy())?;
            jobs.push(Job {
                name: run_name(s, seed),
                cfg,
                processes: false,
            });
        }
    }
    let planned = runner::prepare(&args.out, jobs)?;
    Ok(Plan {
        strategies,
        planned,
        workers,
    })
}

/// Index into `plan.strategies` of a planned run's row.
fn k_of(plan: &Plan, p: &Planned) -> usize {
    plan.strategies
        .iter()
        .position(|(r, _)| p.job.name.starts_with(&format!("{}-seed", r.name())))
        .unwrap_or(0)
}

/// Run the study under the given control (stop flag, progress, step hook;
/// the `swarm experiment` commands pass [`Control::interactive`]).
pub fn run(args: &Table2Args, ctl: &Control) -> Result<(), ExperimentError> {
    let plan = plan(args)?;
    let (stats, summaries) = runner::execute_and_read(&plan.planned, plan.workers, ctl)?;
    let out = &args.out;

    // One row per run.
    let rows: Vec<(Vec<String>, &Summary)> = plan
        .planned
        .iter()
        .zip(&summaries)
        .map(|(p, s)| {
            (
                vec![
                    plan.strategies[k_of(&plan, p)].0.name().to_string(),
                    p.job.cfg.seed.to_string(),
                ],
                s,
            )
        })
        .collect();
    util::write_atomic(
        &out.join("table2_runs.csv"),
        &util::runs_csv(&["strategy", "seed"], &rows),
    )?;

    // Runs per strategy, in seed order.
    let mut by: BTreeMap<usize, Vec<(&Planned, &Summary)>> = BTreeMap::new();
    for (p, s) in plan.planned.iter().zip(&summaries) {
        by.entry(k_of(&plan, p)).or_default().push((p, s));
    }
    let groups: Vec<(Row, Vec<(&Planned, &Summary)>)> = by
        .into_iter()
        .map(|(k, v)| (plan.strategies[k].0, v))
        .collect();

    let (fig_lines, fig_err) = if args.no_figures {
        report::not_drawn("figures")
    } else {
        // The paper's figures: one per strategy, its paper row.
        let fg: Vec<(Strategy, Vec<PathBuf>, Vec<&Summary>)> = groups
            .iter()
            .filter(|(r, _)| *r != Row::CsmpcLocal)
            .map(|(s, v)| {
                (
                    s.strategy(),
                    v.iter().map(|(p, _)| p.dir.clone()).collect(),
                    v.iter().map(|(_, s)| *s).collect(),
                )
            })
            .collect();
        figures::table2_figures(out, &fg)
    };

    let md = markdown(args, &plan, &groups, &summaries, &stats, &fig_lines);
    report::finish(out, "table2.md", &md, fig_err, "a figure")
}

fn markdown(
    args: &Table2Args,
    plan: &Plan,
    groups: &[(Row, Vec<(&Planned, &Summary)>)],
    all: &[Summary],
    stats: &runner::ExecStats,
    fig_lines: &[String],
) -> String {
    let mut md = String::new();
    let seeds_desc = |k: usize| format!("seeds 1..={k}");
    let _ = writeln!(
        md,
        "# Table II — average performance metrics (n = {}, {} s per run)\n",
        args.agents, args.duration
    );
    let _ = writeln!(
        md,
        "Means over the runs of each strategy (one run per seed), next to the paper's Table II \
         (paper: n = 20, 25 runs of 100 s). μa, μp, μδ, cost and collisions are determined by the \
         configuration; solve and wall times are measured on this machine.\n"
    );
    md.push_str(
        "| Strategy | runs | μa (end) | paper μa | μp (end) | μp (time-mean) | paper μp | μδ (end) | μδ (time-mean) | paper μδ | NN distance (m, end) | mean solve time (s) | paper (s) | μJ (m²) | paper μJ |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (s, v) in groups {
        let paper = s.paper();
        let pv = |f: fn((f64, f64, f64, f64)) -> f64| paper.map_or("—".to_string(), |p| g(f(p)));
        let m = |f: &dyn Fn(&Summary) -> f64| mean(v.iter().map(|(_, x)| f(x)));
        let mo = |f: &dyn Fn(&Summary) -> Option<f64>| {
            let xs: Vec<f64> = v.iter().filter_map(|(_, x)| f(x)).collect();
            (xs.len() == v.len()).then(|| mean(xs)).flatten()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            s.display(),
            v.len(),
            go(m(&|x| x.mu_a)),
            if paper.is_some() { "1" } else { "—" },
            go(m(&|x| x.mu_p)),
            go(m(&|x| x.mu_p_time_mean)),
            pv(|p| p.0),
            go(mo(&|x| x.mu_delta)),
            go(mo(&|x| x.mu_delta_time_mean)),
            pv(|p| p.1),
            go(mo(&|x| x.nn_distance_median_m)),
            go(m(&|x| x.solve_time_mean_s)),
            pv(|p| p.2),
            go(m(&|x| x.cost_j)),
            pv(|p| p.3),
        );
    }
    md.push('\n');
    let refs: Vec<&Summary> = all.iter().collect();
    let _ = writeln!(
        md,
        "Packing reference: {}. μδ = |μp − μp_opt| / μp_opt (a fraction).\n",
        report::mu_p_opt_line(&refs)
    );

    md.push_str("## Other metrics\n\n");
    md.push_str(
        "| Strategy | time to μa = 1 (s), mean [min–max] | collisions (steps, all runs) | runs with collisions | infeasible solves (all runs) | min distance (m, over runs) | solve p50 (s, mean of runs) | solve p99 (s, mean of runs) | solve max (s, over runs) | wall time per step (s, mean) |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for (s, v) in groups {
        let tta: Vec<Option<f64>> = v.iter().map(|(_, x)| x.time_to_aggregate_s).collect();
        let coll: u64 = v.iter().map(|(_, x)| x.collisions).sum();
        let coll_runs = v.iter().filter(|(_, x)| x.collisions > 0).count();
        let inf: u64 = v.iter().map(|(_, x)| x.infeasible_solves).sum();
        let mind = v
            .iter()
            .map(|(_, x)| x.min_distance_m)
            .fold(f64::INFINITY, f64::min);
        let smax = v
            .iter()
            .map(|(_, x)| x.solve_time_max_s)
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            s.display(),
            util::time_to_aggregate_cell(&tta),
            coll,
            coll_runs,
            inf,
            g(mind),
            go(mean(v.iter().map(|(_, x)| x.solve_time_p50_s))),
            go(mean(v.iter().map(|(_, x)| x.solve_time_p99_s))),
            g(smax),
            go(mean(v.iter().map(|(_, x)| x.wall_time_per_step_s))),
        );
    }
    md.push('\n');
    let dlow = plan.planned.first().map(|p| p.job.cfg.dlow).unwrap_or(0.45);
    let _ = writeln!(
        md,
        "A collision is a step with some pair at d_ij <= dlow = {} m.\n",
        g(dlow)
    );

    md.push_str("## Runs that did not aggregate or collided\n\n");
    let bad: Vec<String> = groups
        .iter()
        .flat_map(|(_, v)| v.iter())
        .filter(|(_, x)| x.mu_a < 1.0 || x.collisions > 0)
        .map(|(p, x)| {
            format!(
                "- `{}`: μa = {} at the end, {} collision step(s), min distance {} m",
                p.job.name,
                g(x.mu_a),
                x.collisions,
                g(x.min_distance_m)
            )
        })
        .collect();
    if bad.is_empty() {
        md.push_str("None: every run ends with μa = 1 and no step had a pair at d_ij <= dlow.\n\n");
    } else {
        for b in &bad {
            md.push_str(b);
            md.push('\n');
        }
        md.push('\n');
    }

    md.push_str("## Settings\n\n");
    let per: Vec<String> = plan
        .strategies
        .iter()
        .map(|(s, k)| format!("{} {}", s.display(), seeds_desc(*k)))
        .collect();
    let _ = writeln!(
        md,
        "- agents n = {}, {} s per run ({} steps of T = {} s), runs: {}",
        args.agents,
        args.duration,
        plan.planned.first().map(|p| p.job.cfg.steps()).unwrap_or(0),
        plan.planned.first().map(|p| p.job.cfg.dt).unwrap_or(0.0),
        per.join(", ")
    );
    let reduced: Vec<String> = plan
        .strategies
        .iter()
        .filter(|(_, k)| *k < args.seeds)
        .map(|(s, k)| format!("{} has {k} of {} seeds", s.display(), args.seeds))
        .collect();
    if !reduced.is_empty() {
        let _ = writeln!(
            md,
            "- **reduced protocol**: {} (`--strategy-seeds`)",
            reduced.join("; ")
        );
    }
    if args.duration != 100.0 || args.agents != 20 || args.seeds != 25 {
        md.push_str(
            "- **not the paper's protocol** (n = 20, 25 seeds, 100 s): see the values above\n",
        );
    }
    report::push_overrides(&mut md, &args.runs.set, args.note.as_deref());
    let _ = writeln!(
        md,
        "- solve time: wall time of one local solve (cSMPC: of the central solve), measured around \
         the solver call in the single-process simulation, with {} run(s) in parallel",
        plan.workers
    );
    md.push_str(
        "- μp, μδ \"end\": at t = duration; \"time-mean\": mean over every recorded state x_0..x_K \
         (SPEC §4); μJ: swarm cost V summed over the last N states\n",
    );
    report::push_compute(&mut md, all, stats, None, "already finished and reused");
    report::push_provenance(
        &mut md,
        "Per-run values: `table2_runs.csv`; run directories: `runs/`.",
        fig_lines,
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_flags() {
        util::assert_defaults_match_flags::<Table2Args>();
    }
}
