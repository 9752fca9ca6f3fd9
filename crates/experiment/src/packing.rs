//! `swarm experiment packing`: which far-field rule packs the swarm at every
//! size (the evidence for the default `far_field_norm`, `docs/decisions.md`).
//!
//! Every rule is dSMPC with the paper's parameters and one far-field
//! weighting ([`swarm_config::FarFieldNorm`]); each is flown at every size of
//! `--sizes` with seeds 1..=`--seeds`. A rule is written `NORM:VALUE`: for
//! `none` the value is the fixed weight w (`none:1` is eq. 9 as written),
//! for the normalised rules it is their constant c. Writes into `--out DIR`:
//!
//! | file | content |
//! |---|---|
//! | `runs/{rule}-n{n}-seed{S}/` | one run directory per run |
//! | `packing_runs.csv` | one row per run: rule, n, seed and the `summary.json` keys |
//! | `packing.csv` | one row per rule and n: mean and max of the final μδ, the share of runs over- and under-packed, mean μp, median nearest-neighbour distance over dbar, time to μa = 1, collisions, minimum distance, mean solve time, mean and largest barycentre drift over the last 40% of the run |
//! | `packing.md` | mean final μδ per rule (rows) and n (columns), the same for the nearest-neighbour distance and the barycentre drift, the details, the machine and the command |
//! | `packing_mu_delta` (`.png`, `.svg`) | mean final μδ against n, one line per rule |
//! | `packing_nn` (`.png`, `.svg`) | median nearest-neighbour distance over dbar against n, one line per rule |

use crate::report;
use crate::runner::{self, Control, Job, Planned};
use crate::util::{self, g, go, mean};
use crate::ExperimentError;
use std::fmt::Write as _;
use std::path::PathBuf;
use swarm_config::{FarFieldNorm, Strategy};
use swarm_output::Summary;

/// Flags of `swarm experiment packing`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct PackingArgs {
    /// Output directory (run directories go to DIR/runs/).
    #[arg(long, default_value = "results/packing")]
    pub out: PathBuf,
    /// Comma-separated swarm sizes.
    #[arg(long, default_value = "10,20,50,100,150")]
    pub sizes: String,
    /// Number of seeds per rule and size (seeds 1..=K).
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    /// Simulated time per run (s).
    #[arg(long, default_value_t = 100.0)]
    pub duration: f64,
    /// Comma-separated rules `NORM:VALUE` (`none:W` fixes the weight w,
    /// otherwise VALUE is the rule's constant c).
    #[arg(long, default_value = DEFAULT_RULES)]
    pub rules: String,
    /// Worker threads (default: the number of available cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a configuration parameter for every run (TOML key), repeatable;
    /// the far-field keys the rules set are refused.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// A note to print in packing.md.
    #[arg(long)]
    pub note: Option<String>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
}

/// The rules compared by default: eq. 9 as written, and each normalisation
/// near the constant that packs best for it (`docs/decisions.md`).
pub const DEFAULT_RULES: &str =
    "none:1,count:1,first-moment:3,second-moment:5,second-moment:6,spread:1.7,spread:2,radial:0.35,radial-core:0.35,radial-depth:0.35,saturated:0.35,shell:0.12,shell-floor:0.12";

impl Default for PackingArgs {
    /// The committed study (the same values as the flags' defaults).
    fn default() -> Self {
        PackingArgs {
            out: PathBuf::from("results/packing"),
            sizes: "10,20,50,100,150".into(),
            seeds: 3,
            duration: 100.0,
            rules: DEFAULT_RULES.into(),
            jobs: None,
            set: Vec::new(),
            note: None,
            no_figures: false,
        }
    }
}

/// One far-field rule of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct Rule {
    /// The normalisation.
    pub norm: FarFieldNorm,
    /// w for `none`, c otherwise.
    pub value: f64,
}

impl Rule {
    /// Parse `NORM:VALUE`.
    pub fn parse(s: &str) -> Result<Rule, ExperimentError> {
        let bad = |why: String| ExperimentError::Invalid(format!("--rules {s:?}: {why}"));
        let (n, v) = s
            .split_once(':')
            .ok_or_else(|| bad("expected NORM:VALUE, e.g. second-moment:5".into()))?;
        let norm: FarFieldNorm = n.trim().parse().map_err(|e| bad(format!("{e}")))?;
        let value: f64 = v
            .trim()
            .parse()
            .map_err(|_| bad(format!("{:?} is not a number", v.trim())))?;
        Ok(Rule { norm, value })
    }

    /// Name used in run directories and tables, e.g. `second-moment-c5`.
    pub fn name(&self) -> String {
        let key = if self.norm == FarFieldNorm::None {
            "w"
        } else {
            "c"
        };
        format!("{}-{key}{}", self.norm.as_str(), self.value)
    }

    /// The `(key, value)` settings of the rule. The key the rule does not use
    /// (`far_field_gain` for `none`, `far_field_weight` otherwise) is pinned
    /// to 1, so that a run's configuration, and whether a finished run can
    /// be reused, does not depend on the defaults of the day.
    fn sets(&self) -> [(&'static str, String); 3] {
        let (used, unused) = if self.norm == FarFieldNorm::None {
            ("far_field_weight", "far_field_gain")
        } else {
            ("far_field_gain", "far_field_weight")
        };
        [
            ("far_field_norm", self.norm.as_str().to_string()),
            (used, self.value.to_string()),
            (unused, "1".to_string()),
        ]
    }
}

/// Keys the rules set; `--set` may not change them.
const RULE_KEYS: &[&str] = &[
    "far_field",
    "far_field_norm",
    "far_field_weight",
    "far_field_gain",
];

/// Run directory name of one run.
pub fn run_name(rule: &Rule, n: usize, seed: u64) -> String {
    format!("{}-n{n}-seed{seed}", rule.name())
}

struct Plan {
    rules: Vec<Rule>,
    sizes: Vec<usize>,
    planned: Vec<Planned>,
    workers: usize,
}

fn plan(args: &PackingArgs) -> Result<Plan, ExperimentError> {
    util::check_seeds(args.seeds)?;
    util::check_duration(args.duration)?;
    let workers = util::resolve_jobs(args.jobs)?;
    let sizes = util::parse_sizes(&args.sizes)?;
    let mut rules: Vec<Rule> = Vec::new();
    for r in util::split_list(&args.rules) {
        let rule = Rule::parse(r)?;
        if rules.iter().any(|x| x.name() == rule.name()) {
            return Err(ExperimentError::Invalid(format!(
                "--rules: {r:?} is listed twice"
            )));
        }
        rules.push(rule);
    }
    if rules.is_empty() {
        return Err(ExperimentError::Invalid(format!(
            "--rules {:?}: no rule given",
            args.rules
        )));
    }
    for s in &args.set {
        let key = s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim();
        if RULE_KEYS.contains(&key) {
            return Err(ExperimentError::Invalid(format!(
                "--set {s:?}: `{key}` is set by the rules (use --rules)"
            )));
        }
    }
    let base = util::base_config(&args.set)?;
    let mut jobs = Vec::new();
    for rule in &rules {
        let mut with_rule = base.clone();
        for (k, v) in rule.sets() {
            with_rule
                .set(k, &v)
                .map_err(|e| ExperimentError::Invalid(format!("--rules {}: {e}", rule.name())))?;
        }
        for &n in &sizes {
            for seed in 1..=args.seeds as u64 {
                let cfg = util::run_config(&with_rule, n, seed, args.duration, Strategy::Dsmpc)?;
                jobs.push(Job {
                    name: run_name(rule, n, seed),
                    cfg,
                    processes: false,
                });
            }
        }
    }
    let planned = runner::prepare(&args.out, jobs)?;
    Ok(Plan {
        rules,
        sizes,
        planned,
        workers,
    })
}

/// The figures of one rule at one size.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// Runs.
    pub runs: usize,
    /// Mean final μδ.
    pub mu_delta_mean: Option<f64>,
    /// Largest final μδ of a run.
    pub mu_delta_max: Option<f64>,
    /// Runs that ended denser than μp_opt.
    pub over: usize,
    /// Mean final μp.
    pub mu_p_mean: Option<f64>,
    /// Mean of the runs' median nearest-neighbour distance, over dbar.
    pub nn_over_dbar: Option<f64>,
    /// Mean time to μa = 1 of the runs that got there.
    pub time_to_aggregate: Option<f64>,
    /// Runs that reached μa = 1 by the end.
    pub aggregated: usize,
    /// Collision steps, all runs.
    pub collisions: u64,
    /// Smallest distance of any run.
    pub min_distance: f64,
    /// Mean solve time (s).
    pub solve_time_mean: Option<f64>,
    /// Mean and largest barycentre drift over the last 40% of the runs (m).
    pub drift_mean: Option<f64>,
    pub drift_max: Option<f64>,
}

/// Summarise the runs of one rule at one size.
pub fn cell(sums: &[&Summary]) -> Cell {
    let deltas: Vec<f64> = sums.iter().filter_map(|s| s.mu_delta).collect();
    let dbar = |s: &Summary| {
        s.config
            .get("dbar")
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(f64::NAN)
    };
    Cell {
        runs: sums.len(),
        mu_delta_mean: mean(deltas.iter().copied()),
        mu_delta_max: deltas.iter().copied().reduce(f64::max),
        over: sums
            .iter()
            .filter(|s| s.mu_p_opt.is_some_and(|o| s.mu_p > o))
            .count(),
        mu_p_mean: mean(sums.iter().map(|s| s.mu_p)),
        nn_over_dbar: mean(
            sums.iter()
                .filter_map(|s| s.nn_distance_median_m.map(|d| d / dbar(s))),
        ),
        time_to_aggregate: mean(sums.iter().filter_map(|s| s.time_to_aggregate_s)),
        aggregated: sums.iter().filter(|s| s.mu_a >= 1.0).count(),
        collisions: sums.iter().map(|s| s.collisions).sum(),
        min_distance: sums
            .iter()
            .map(|s| s.min_distance_m)
            .fold(f64::INFINITY, f64::min),
        solve_time_mean: mean(sums.iter().map(|s| s.solve_time_mean_s)),
        drift_mean: mean(sums.iter().filter_map(|s| s.barycentre_drift_m)),
        drift_max: sums
            .iter()
            .filter_map(|s| s.barycentre_drift_m)
            .reduce(f64::max),
    }
}

/// Run the study under the given control (stop flag, progress, step hook;
/// the `swarm experiment` commands pass [`Control::interactive`]).
pub fn run(args: &PackingArgs, ctl: &Control) -> Result<(), ExperimentError> {
    let plan = plan(args)?;
    let (stats, summaries) = runner::execute_and_read(&plan.planned, plan.workers, ctl)?;
    let out = &args.out;

    let per_rule = plan.planned.len() / plan.rules.len();
    let rows: Vec<(Vec<String>, &Summary)> = plan
        .planned
        .iter()
        .zip(&summaries)
        .enumerate()
        .map(|(k, (p, s))| {
            (
                vec![
                    plan.rules[k / per_rule].name(),
                    p.job.cfg.agents.to_string(),
                    p.job.cfg.seed.to_string(),
                ],
                s,
            )
        })
        .collect();
    util::write_atomic(
        &out.join("packing_runs.csv"),
        &util::runs_csv(&["rule", "n", "seed"], &rows),
    )?;

    // cells[rule][size]
    let cells: Vec<Vec<Cell>> = plan
        .rules
        .iter()
        .enumerate()
        .map(|(r, _)| {
            plan.sizes
                .iter()
                .map(|&n| {
                    let sums: Vec<&Summary> = summaries[r * per_rule..(r + 1) * per_rule]
                        .iter()
                        .filter(|s| s.n_agents == n)
                        .collect();
                    cell(&sums)
                })
                .collect()
        })
        .collect();
    util::write_atomic(&out.join("packing.csv"), &csv(&plan, &cells))?;

    let (fig_lines, fig_err) = if args.no_figures {
        report::not_drawn("figures")
    } else {
        figures(out, &plan, &cells)
    };
    let md = markdown(args, &plan, &cells, &summaries, &stats, &fig_lines);
    report::finish(out, "packing.md", &md, fig_err, "a figure")
}

fn csv(plan: &Plan, cells: &[Vec<Cell>]) -> String {
    let mut csv = String::from(
        "rule,far_field_norm,value,n,runs,mu_delta_mean,mu_delta_max,runs_over_packed,mu_p_mean,\
         nn_distance_median_over_dbar,runs_aggregated,time_to_aggregate_mean_s,collisions,\
         min_distance_m,solve_time_mean_s,barycentre_drift_mean_m,barycentre_drift_max_m\n",
    );
    for (rule, row) in plan.rules.iter().zip(cells) {
        for (&n, c) in plan.sizes.iter().zip(row) {
            let _ = writeln!(
                csv,
                "{},{},{},{n},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                rule.name(),
                rule.norm,
                rule.value,
                c.runs,
                util::csv_opt(c.mu_delta_mean),
                util::csv_opt(c.mu_delta_max),
                c.over,
                util::csv_opt(c.mu_p_mean),
                util::csv_opt(c.nn_over_dbar),
                c.aggregated,
                util::csv_opt(c.time_to_aggregate),
                c.collisions,
                c.min_distance,
                util::csv_opt(c.solve_time_mean),
                util::csv_opt(c.drift_mean),
                util::csv_opt(c.drift_max),
            );
        }
    }
    csv
}

fn figures(
    out: &std::path::Path,
    plan: &Plan,
    cells: &[Vec<Cell>],
) -> (Vec<String>, Option<String>) {
    let x: Vec<f64> = plan.sizes.iter().map(|&n| n as f64).collect();
    let lines = |f: &dyn Fn(&Cell) -> Option<f64>| -> Vec<swarm_plot::Line> {
        plan.rules
            .iter()
            .zip(cells)
            .map(|(r, row)| swarm_plot::Line {
                label: r.name(),
                points: x
                    .iter()
                    .zip(row)
                    .filter_map(|(&x, c)| f(c).map(|y| (x, y)))
                    .collect(),
            })
            .collect()
    };
    let figs = [
        (
            "packing_mu_delta",
            "final packing error μδ (mean over seeds) against n, one line per far-field rule",
            lines(&|c| c.mu_delta_mean),
            "mean final μδ",
            vec![(0.07, "0.07 (paper's cSMPC: 0.0712)".to_string())],
        ),
        (
            "packing_nn",
            "median nearest-neighbour distance at the end over dbar against n",
            lines(&|c| c.nn_over_dbar),
            "nearest-neighbour distance / dbar",
            vec![(1.0, "dbar".to_string()), (0.85, "0.85 dbar".to_string())],
        ),
    ];
    let mut out_lines = Vec::new();
    for (stem, what, series, y_label, refs) in figs {
        let r = swarm_plot::plot_lines(
            &series,
            &refs,
            "swarm size n",
            y_label,
            &format!("dSMPC, far-field rules: {what}"),
            &out.join(stem),
        );
        if let Err(e) = r {
            return (out_lines, Some(e.to_string()));
        }
        out_lines.push(crate::figures::figure_line(stem, what));
    }
    (out_lines, None)
}

fn markdown(
    args: &PackingArgs,
    plan: &Plan,
    cells: &[Vec<Cell>],
    all: &[Summary],
    stats: &runner::ExecStats,
    fig_lines: &[String],
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Packing — the far-field rule against the swarm size\n\n\
         dSMPC, paper Table I parameters, {} seed(s) per rule and size, {} s per run. A rule is \
         the far-field weight w_i of agent i (`far_field_norm`, `docs/decisions.md`): `none-w1` is \
         eq. 9 as written (every far pair at weight 1); the others normalise w_i per agent and \
         step with the constant c. μδ = |μp − μp_opt| / μp_opt at the end of the run (a \
         fraction).\n",
        args.seeds, args.duration
    );
    // One table per quantity: a row per rule, a column per n.
    let table = |md: &mut String, title: &str, what: &str, cell: &dyn Fn(&Cell) -> String| {
        let _ = write!(md, "{title}| rule ({what}) |");
        for n in &plan.sizes {
            let _ = write!(md, " n = {n} |");
        }
        md.push_str("\n|---|");
        md.push_str(&"---|".repeat(plan.sizes.len()));
        md.push('\n');
        for (rule, row) in plan.rules.iter().zip(cells) {
            let _ = write!(md, "| `{}` |", rule.name());
            for c in row {
                let _ = write!(md, " {} |", cell(c));
            }
            md.push('\n');
        }
    };
    table(
        &mut md,
        "## Mean final μδ (max over seeds in brackets)\n\n",
        "mean μδ [max]",
        &|c| format!("{} [{}]", go(c.mu_delta_mean), go(c.mu_delta_max)),
    );
    table(
        &mut md,
        "\n## Median nearest-neighbour distance at the end, over dbar (mean over seeds)\n\n",
        "NN / dbar",
        &|c| go(c.nn_over_dbar),
    );
    table(
        &mut md,
        "\n## Barycentre drift over the last 40% of the run (m, mean over seeds [max])\n\n\
         A packed swarm should stay where it gathered; per-agent far weights \
         (`far_field_pairs = agent`) can move it as a whole.\n\n",
        "drift m [max]",
        &|c| format!("{} [{}]", go(c.drift_mean), go(c.drift_max)),
    );
    md.push_str(
        "\n## Details\n\n| rule | n | runs | mean μp | runs over-packed | time to μa = 1 (s, mean) | \
         runs with μa = 1 | collision steps | min distance (m) | mean solve (s) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (rule, row) in plan.rules.iter().zip(cells) {
        for (n, c) in plan.sizes.iter().zip(row) {
            let _ = writeln!(
                md,
                "| `{}` | {n} | {} | {} | {} | {} | {} | {} | {} | {} |",
                rule.name(),
                c.runs,
                go(c.mu_p_mean),
                c.over,
                go(c.time_to_aggregate),
                c.aggregated,
                c.collisions,
                g(c.min_distance),
                go(c.solve_time_mean),
            );
        }
    }
    let refs: Vec<&Summary> = all.iter().collect();
    let _ = writeln!(
        md,
        "\nPacking references: {}.\n",
        report::mu_p_opt_line(&refs)
    );
    md.push_str("## Settings\n\n");
    let _ = writeln!(
        md,
        "- sizes {:?}, seeds 1..={}, {} s per run, dSMPC; rules {}",
        plan.sizes,
        args.seeds,
        args.duration,
        plan.rules
            .iter()
            .map(|r| format!("`{}`", r.name()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    report::push_overrides(&mut md, &args.set, args.note.as_deref());
    report::push_compute(&mut md, all, stats, Some(plan.workers), "reused");
    report::push_provenance(
        &mut md,
        "Per rule and size: `packing.csv`; per run: `packing_runs.csv`.",
        fig_lines,
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_flags() {
        util::assert_defaults_match_flags::<PackingArgs>();
    }

    #[test]
    fn a_rule_pins_every_far_field_key() {
        for r in ["none:0.1", "spread:2", "count:1"] {
            let keys: Vec<&str> = Rule::parse(r)
                .unwrap()
                .sets()
                .iter()
                .map(|(k, _)| *k)
                .collect();
            for k in ["far_field_norm", "far_field_weight", "far_field_gain"] {
                assert!(keys.contains(&k), "{r} leaves {k} to the default");
            }
        }
    }

    #[test]
    fn rules_parse_and_name() {
        let r = Rule::parse("second-moment:5").unwrap();
        assert_eq!(r.norm, FarFieldNorm::SecondMoment);
        assert_eq!(r.name(), "second-moment-c5");
        assert_eq!(Rule::parse("none:0.1").unwrap().name(), "none-w0.1");
        for bad in ["second-moment", "squares:5", "count:x"] {
            let e = Rule::parse(bad).unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
    }

    #[test]
    fn bad_flags_are_refused_before_anything_is_written() {
        let out = std::env::temp_dir().join(format!("swarm-packing-plan-{}", std::process::id()));
        for a in [
            PackingArgs {
                rules: "count:2,count:2".into(),
                ..Default::default()
            },
            PackingArgs {
                rules: "count:0".into(),
                ..Default::default()
            },
            PackingArgs {
                set: vec!["far_field_gain=3".into()],
                ..Default::default()
            },
            PackingArgs {
                sizes: "10,x".into(),
                ..Default::default()
            },
        ] {
            let a = PackingArgs {
                out: out.clone(),
                ..a
            };
            assert!(
                matches!(plan(&a), Err(ExperimentError::Invalid(_))),
                "{a:?}"
            );
        }
        assert!(!out.exists(), "planning writes nothing");
    }
}
