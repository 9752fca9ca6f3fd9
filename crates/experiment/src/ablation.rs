//! `swarm experiment ablation`: what the options the paper leaves open do
//! (SPEC §3, Remark 4.1), for dSMPC.
//!
//! Every variant is the baseline (the paper's choices plus the default far
//! field: `lower_index = hold`, `solve_order = descending`, `far_field = held`,
//! `far_field_norm = spread`, `far_field_gain = 2`, see `docs/decisions.md`)
//! with one option changed; see [`VARIANTS`].
//! Writes into `--out DIR`:
//!
//! | file | content |
//! |---|---|
//! | `runs/{variant}-seed{S}/` | one run directory per run |
//! | `ablation_runs.csv` | one row per run: variant, seed and the `summary.json` keys |
//! | `ablation.csv` | one row per variant: means of μδ (end, time-mean), μp, time to μa = 1 and how many runs got there, mean solve time, collisions |
//! | `ablation.md` | the same as a table, with the settings, the machine and the command |
//! | `ablation_{variant}` (`.png`, `.svg`) | μa/μp bands of each variant, the baseline faint behind |

use crate::report;
use crate::runner::{self, Control, Job, Planned, RunSettings};
use crate::util::{self, apply_settings, go, mean};
use crate::{figures, ExperimentError};
use std::fmt::Write as _;
use std::path::PathBuf;
use swarm_config::Strategy;
use swarm_output::Summary;

/// One ablation variant: name, the settings it changes, what it tests.
pub struct Variant {
    /// Name (run directories `{name}-seed{S}`).
    pub name: &'static str,
    /// `(key, value)` applied on top of the baseline.
    pub set: &'static [(&'static str, &'static str)],
    /// What it tests, for the report.
    pub what: &'static str,
}

/// The settings every variant starts from.
pub const BASELINE: &[(&str, &str)] = &[
    ("lower_index", "hold"),
    ("solve_order", "descending"),
    ("far_field", "held"),
    ("far_field_norm", "shell-floor"),
    ("far_field_gain", "0.12"),
    ("far_field_weight", "1.0"),
];

/// The variants, in report order.
pub const VARIANTS: &[Variant] = &[
    Variant {
        name: "baseline",
        set: &[],
        what: "paper's choices: lower-index members hold still, descending order; far field held, the default rule",
    },
    Variant {
        name: "lower-index-shifted-plan",
        set: &[("lower_index", "shifted-plan")],
        what: "lower-index members repeat their previous plan shifted by one step",
    },
    Variant {
        name: "order-ascending",
        set: &[("solve_order", "ascending")],
        what: "agent 1 solves first",
    },
    Variant {
        name: "order-outside-in",
        set: &[("solve_order", "outside-in")],
        what: "farthest from the barycentre solves first",
    },
    Variant {
        name: "order-inside-out",
        set: &[("solve_order", "inside-out")],
        what: "nearest to the barycentre solves first",
    },
    Variant {
        name: "far-gain-half",
        set: &[("far_field_gain", "0.06")],
        what: "the default far-field rule at half its constant",
    },
    Variant {
        name: "far-gain-double",
        set: &[("far_field_gain", "0.24")],
        what: "the default far-field rule at twice its constant",
    },
    Variant {
        name: "far-shell",
        set: &[("far_field_norm", "shell")],
        what: "the shell rule without the small-swarm floor and easing, c = 0.12: the previous default",
    },
    Variant {
        name: "far-saturated",
        set: &[("far_field_norm", "saturated"), ("far_field_gain", "0.35")],
        what: "the saturated rule (with its core trap, no shell factor), c = 0.35: an earlier default",
    },
    Variant {
        name: "far-radial",
        set: &[("far_field_norm", "radial"), ("far_field_gain", "0.35")],
        what: "the radial rule, rho_i^2 unsaturated, no core trap, no shell factor, c = 0.35: an earlier default",
    },
    Variant {
        name: "far-radial-depth",
        set: &[("far_field_norm", "radial-depth"), ("far_field_gain", "0.35")],
        what: "the saturated rule without the saturation of rho_i^2, c = 0.35",
    },
    Variant {
        name: "far-spread-c2",
        set: &[("far_field_norm", "spread"), ("far_field_gain", "2.0")],
        what: "the spread trap (stiffness the same at every depth), c = 2: an earlier default",
    },
    Variant {
        name: "far-unnormalised-w1",
        set: &[("far_field_norm", "none")],
        what: "every far pair at weight 1: eq. 9 as written, the first default",
    },
    Variant {
        name: "far-unnormalised-w0.1",
        set: &[("far_field_norm", "none"), ("far_field_weight", "0.1")],
        what: "every far pair at weight 0.1 (fits n = 20 only)",
    },
    Variant {
        name: "far-field-none",
        set: &[("far_field", "none")],
        what: "literal eq. 15: agents outside the cluster are ignored",
    },
];

/// Flags of `swarm experiment ablation`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
// The shared `--set` of [`RunSettings`], with the keys this study refuses.
#[command(mut_arg("set", |a| a.help(
    "Override a configuration parameter for every run (TOML key), repeatable; \
     the keys the variants change are refused"
)))]
pub struct AblationArgs {
    /// Output directory (run directories go to DIR/runs/).
    #[arg(long, default_value = "results/ablation")]
    pub out: PathBuf,
    /// Swarm size n.
    #[arg(long, default_value_t = 20)]
    pub agents: usize,
    /// Number of seeds per variant (seeds 1..=K).
    #[arg(long, default_value_t = 5)]
    pub seeds: usize,
    /// Simulated time per run (s).
    #[arg(long, default_value_t = 100.0)]
    pub duration: f64,
    /// Comma-separated variants, or `all`.
    #[arg(long, default_value = "all")]
    pub variants: String,
    #[command(flatten)]
    pub runs: RunSettings,
    /// A note to print in ablation.md.
    #[arg(long)]
    pub note: Option<String>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
}

impl Default for AblationArgs {
    /// The same values as the flags' defaults.
    fn default() -> Self {
        AblationArgs {
            out: PathBuf::from("results/ablation"),
            agents: 20,
            seeds: 5,
            duration: 100.0,
            variants: "all".into(),
            runs: RunSettings::default(),
            note: None,
            no_figures: false,
        }
    }
}

/// Run directory name of one run.
pub fn run_name(variant: &str, seed: u64) -> String {
    format!("{variant}-seed{seed}")
}

struct Plan {
    variants: Vec<&'static Variant>,
    planned: Vec<Planned>,
    workers: usize,
}

fn plan(args: &AblationArgs) -> Result<Plan, ExperimentError> {
    util::check_seeds(args.seeds)?;
    util::check_duration(args.duration)?;
    let workers = util::resolve_jobs(args.runs.jobs)?;
    for s in &args.runs.set {
        let k = s.split_once('=').map(|(k, _)| k.trim()).unwrap_or(s);
        if BASELINE.iter().any(|(b, _)| *b == k) {
            return Err(ExperimentError::Invalid(format!(
                "--set {s:?}: `{k}` is what the ablation varies (choose variants with --variants)"
            )));
        }
    }
    let variants = util::pick_variants(&args.variants, VARIANTS, |v| v.name)?;
    let mut base = util::base_config(&args.runs.set)?;
    apply_settings(&mut base, BASELINE)?;
    let mut jobs = Vec::new();
    for v in &variants {
        let mut vb = base.clone();
        apply_settings(&mut vb, v.set)?;
        for seed in 1..=args.seeds as u64 {
            let cfg = util::run_config(&vb, args.agents, seed, args.duration, Strategy::Dsmpc)?;
            jobs.push(Job {
                name: run_name(v.name, seed),
                cfg,
                processes: false,
            });
        }
    }
    let planned = runner::prepare(&args.out, jobs)?;
    Ok(Plan {
        variants,
        planned,
        workers,
    })
}

/// Run the study under the given control (stop flag, progress, step hook;
/// the `swarm experiment` commands pass [`Control::interactive`]).
pub fn run(args: &AblationArgs, ctl: &Control) -> Result<(), ExperimentError> {
    let plan = plan(args)?;
    let (stats, summaries) = runner::execute_and_read(&plan.planned, plan.workers, ctl)?;
    let out = &args.out;
    let per_run = args.seeds;

    let names: Vec<&str> = plan.variants.iter().map(|v| v.name).collect();
    util::write_variant_runs_csv(
        &out.join("ablation_runs.csv"),
        &names,
        per_run,
        &plan.planned,
        &summaries,
    )?;

    let groups: Vec<(&Variant, Vec<(&Planned, &Summary)>)> = plan
        .variants
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let r = k * per_run..(k + 1) * per_run;
            (
                *v,
                plan.planned[r.clone()].iter().zip(&summaries[r]).collect(),
            )
        })
        .collect();

    let mut csv = String::from(
        "variant,changes,runs,mu_a_mean,mu_p_mean,mu_p_time_mean,mu_delta_mean,mu_delta_time_mean,\
         runs_aggregated,time_to_aggregate_mean_s,solve_time_mean_s,cost_j_mean,collisions,\
         infeasible_solves,min_distance_m\n",
    );
    for (v, rs) in &groups {
        let s: Vec<&Summary> = rs.iter().map(|(_, s)| *s).collect();
        let tta: Vec<f64> = s.iter().filter_map(|x| x.time_to_aggregate_s).collect();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            v.name,
            util::csv_text(&changes(v)),
            s.len(),
            util::csv_opt(mean(s.iter().map(|x| x.mu_a))),
            util::csv_opt(mean(s.iter().map(|x| x.mu_p))),
            util::csv_opt(mean(s.iter().map(|x| x.mu_p_time_mean))),
            util::csv_opt(mean(s.iter().filter_map(|x| x.mu_delta))),
            util::csv_opt(mean(s.iter().filter_map(|x| x.mu_delta_time_mean))),
            tta.len(),
            util::csv_opt(mean(tta.iter().copied())),
            util::csv_opt(mean(s.iter().map(|x| x.solve_time_mean_s))),
            util::csv_opt(mean(s.iter().map(|x| x.cost_j))),
            s.iter().map(|x| x.collisions).sum::<u64>(),
            s.iter().map(|x| x.infeasible_solves).sum::<u64>(),
            s.iter()
                .map(|x| x.min_distance_m)
                .fold(f64::INFINITY, f64::min),
        );
    }
    util::write_atomic(&out.join("ablation.csv"), &csv)?;

    let (fig_lines, fig_err) = if args.no_figures {
        report::not_drawn("figures")
    } else {
        let v: Vec<(String, Vec<PathBuf>)> = groups
            .iter()
            .map(|(v, rs)| {
                (
                    v.name.to_string(),
                    rs.iter().map(|(p, _)| p.dir.clone()).collect(),
                )
            })
            .collect();
        let opt = summaries.iter().find_map(|s| s.mu_p_opt);
        figures::ablation_figures(out, &v, opt)
    };

    let md = markdown(args, &plan, &groups, &summaries, &stats, &fig_lines);
    report::finish(out, "ablation.md", &md, fig_err, "a figure")
}

fn changes(v: &Variant) -> String {
    if v.set.is_empty() {
        "(none)".into()
    } else {
        v.set
            .iter()
            .map(|(k, x)| format!("{k}={x}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

fn markdown(
    args: &AblationArgs,
    plan: &Plan,
    groups: &[(&Variant, Vec<(&Planned, &Summary)>)],
    all: &[Summary],
    stats: &runner::ExecStats,
    fig_lines: &[String],
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Ablation — the options the paper leaves open (dSMPC, n = {}, {} seed(s), {} s)\n",
        args.agents, args.seeds, args.duration
    );
    let _ = writeln!(
        md,
        "Each variant is the baseline (`{}`) with one setting changed. Means over seeds 1..={}.\n",
        BASELINE
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" "),
        args.seeds
    );
    md.push_str("| variant | change | runs | μa (end) | μp (end) | μp (time-mean) | μδ (end) | μδ (time-mean) | time to μa = 1 (s) | mean solve time (s) | μJ (m²) | collisions | infeasible solves |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (v, rs) in groups {
        let s: Vec<&Summary> = rs.iter().map(|(_, s)| *s).collect();
        let tta: Vec<Option<f64>> = s.iter().map(|x| x.time_to_aggregate_s).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            v.name,
            changes(v),
            s.len(),
            go(mean(s.iter().map(|x| x.mu_a))),
            go(mean(s.iter().map(|x| x.mu_p))),
            go(mean(s.iter().map(|x| x.mu_p_time_mean))),
            go(mean(s.iter().filter_map(|x| x.mu_delta))),
            go(mean(s.iter().filter_map(|x| x.mu_delta_time_mean))),
            util::time_to_aggregate_cell(&tta),
            go(mean(s.iter().map(|x| x.solve_time_mean_s))),
            go(mean(s.iter().map(|x| x.cost_j))),
            s.iter().map(|x| x.collisions).sum::<u64>(),
            s.iter().map(|x| x.infeasible_solves).sum::<u64>(),
        );
    }
    md.push('\n');
    let refs: Vec<&Summary> = all.iter().collect();
    let _ = writeln!(
        md,
        "Packing reference: {}. μδ = |μp − μp_opt| / μp_opt (a fraction).\n",
        report::mu_p_opt_line(&refs)
    );

    md.push_str("## Reading\n\n");
    for (v, rs) in groups {
        let never = rs
            .iter()
            .filter(|(_, s)| s.time_to_aggregate_s.is_none())
            .count();
        let coll: u64 = rs.iter().map(|(_, s)| s.collisions).sum();
        let mut line = format!("- `{}`: {}.", v.name, v.what);
        if never == rs.len() {
            let _ = write!(
                line,
                " **Never reached μa = 1 in any of its {} run(s)** (final μa {}).",
                rs.len(),
                go(mean(rs.iter().map(|(_, s)| s.mu_a)))
            );
            if v.name == "far-field-none" {
                line.push_str(
                    " Expected (SPEC §3): with r_cl = 4 l and a 1 m grid start most clusters are \
                     empty, so the literal eq. 15 gives agents nothing to move towards.",
                );
            }
        } else if never > 0 {
            let _ = write!(
                line,
                " {never} of {} run(s) never reached μa = 1.",
                rs.len()
            );
        }
        if coll > 0 {
            let _ = write!(line, " {coll} collision step(s).");
        }
        md.push_str(&line);
        md.push('\n');
    }
    md.push('\n');

    md.push_str("## Settings\n\n");
    let _ = writeln!(
        md,
        "- dSMPC, n = {}, seeds 1..={}, {} s per run ({} steps)",
        args.agents,
        args.seeds,
        args.duration,
        plan.planned.first().map(|p| p.job.cfg.steps()).unwrap_or(0)
    );
    report::push_overrides(&mut md, &args.runs.set, args.note.as_deref());
    let _ = writeln!(
        md,
        "- solve time measured around the solver call in the single-process simulation, {} run(s) in parallel",
        plan.workers
    );
    report::push_compute(&mut md, all, stats, None, "reused");
    report::push_provenance(
        &mut md,
        "Per-variant values: `ablation.csv`; per run: `ablation_runs.csv`.",
        fig_lines,
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_flags() {
        util::assert_defaults_match_flags::<AblationArgs>();
    }

    #[test]
    fn every_variant_is_a_valid_configuration() {
        let a = AblationArgs {
            out: std::env::temp_dir().join("swarm-exp-ablation-never-written"),
            ..Default::default()
        };
        let p = plan(&a).unwrap();
        assert_eq!(p.planned.len(), VARIANTS.len() * 5);
        let none = p
            .planned
            .iter()
            .find(|x| x.job.name == "far-field-none-seed1")
            .unwrap();
        assert_eq!(none.job.cfg.far_field, swarm_config::FarField::None);
        assert!(!a.out.exists());
    }

    #[test]
    fn baseline_is_the_default_configuration() {
        let mut c = swarm_config::Config::default();
        apply_settings(&mut c, BASELINE).unwrap();
        assert_eq!(c, swarm_config::Config::default());
    }

    #[test]
    fn refuses_varied_keys_and_unknown_variants() {
        let a = AblationArgs {
            runs: RunSettings {
                set: vec!["solve_order=ascending".into()],
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(matches!(plan(&a), Err(ExperimentError::Invalid(m)) if m.contains("solve_order")));
        let a = AblationArgs {
            variants: "baseline,bogus".into(),
            ..Default::default()
        };
        assert!(matches!(plan(&a), Err(ExperimentError::Invalid(m)) if m.contains("bogus")));
    }
}
