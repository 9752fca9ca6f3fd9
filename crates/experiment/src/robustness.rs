//! `swarm experiment robustness`: where dSMPC holds and where it breaks
//! under the paper's future work (`docs/robustness.md`): gusts and bounded
//! disturbances on the true velocity, measurement noise, late and lost
//! plans, a fixed obstacle at the start barycentre and one crossing the
//! packed swarm.
//!
//! Every variant is the default configuration with one knob turned; see
//! [`VARIANTS`]. Writes into `--out DIR`:
//!
//! | file | content |
//! |---|---|
//! | `runs/{variant}-seed{S}/` | one run directory per run |
//! | `robustness_runs.csv` | one row per run: variant, seed and the `summary.json` keys |
//! | `robustness.csv` | one row per variant: its knob and level, μa, μp, collisions, smallest distance, obstacle collisions and clearance |
//! | `robustness.md` | the same as a table, each knob's envelope (the largest level with no collision of either kind in any run), the settings and the command |
//! | `robustness_{variant}` (`.png`, `.svg`) | μa/μp bands of each variant, the baseline faint behind |

use crate::report;
use crate::runner::{self, Control, Job, Planned};
use crate::util::{self, g, go, mean};
use crate::ExperimentError;
use std::fmt::Write as _;
use std::path::PathBuf;
use swarm_config::{Config, Obstacle, Strategy};
use swarm_output::Summary;

/// The obstacle scenarios a variant can add.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// No obstacle.
    None,
    /// A fixed sphere in the start grid's cell that holds the start
    /// barycentre (centred in the cell, so it clears every grid point).
    Fixed,
    /// A sphere that crosses the packed swarm through its start barycentre
    /// at [`CROSS_SPEED`], passing it at [`CROSS_AT_S`].
    Crossing,
}

/// Radius of the fixed obstacle (m): a cell centre is 0.866 m from every
/// grid point, so it clears them with the default margin.
pub const FIXED_RADIUS: f64 = 0.6;
/// Radius of the crossing obstacle (m).
pub const CROSS_RADIUS: f64 = 0.4;
/// Speed of the crossing obstacle (m/s), below the slowest escape of an
/// agent (`vbar / sqrt 3`, 0.058 m/s).
pub const CROSS_SPEED: f64 = 0.03;
/// When the crossing obstacle passes the start barycentre (s).
pub const CROSS_AT_S: f64 = 60.0;

/// One variant: name, the knob (for the envelope), its level, the settings.
pub struct Variant {
    /// Name (run directories `{name}-seed{S}`).
    pub name: &'static str,
    /// The knob it turns (variants of one knob form its sweep).
    pub knob: &'static str,
    /// The knob's level, as a number (for the envelope).
    pub level: f64,
    /// `(key, value)` applied on top of the defaults.
    pub set: &'static [(&'static str, &'static str)],
    /// The obstacle scenario.
    pub scenario: Scenario,
}

const fn v(
    name: &'static str,
    knob: &'static str,
    level: f64,
    set: &'static [(&'static str, &'static str)],
) -> Variant {
    Variant {
        name,
        knob,
        level,
        set,
        scenario: Scenario::None,
    }
}

/// The variants, in report order (the small default sweep).
pub const VARIANTS: &[Variant] = &[
    v("baseline", "none", 0.0, &[]),
    v(
        "gust-0.025",
        "gust (m/s)",
        0.025,
        &[("disturbance", "gust"), ("disturbance_magnitude", "0.025")],
    ),
    v(
        "gust-0.05",
        "gust (m/s)",
        0.05,
        &[("disturbance", "gust"), ("disturbance_magnitude", "0.05")],
    ),
    v(
        "gust-0.1",
        "gust (m/s)",
        0.1,
        &[("disturbance", "gust"), ("disturbance_magnitude", "0.1")],
    ),
    v(
        "uniform-0.1",
        "uniform disturbance (m/s)",
        0.1,
        &[("disturbance", "uniform"), ("disturbance_magnitude", "0.1")],
    ),
    v(
        "noise-0.005",
        "measurement noise (m, RMS)",
        0.005,
        &[("noise", "gaussian"), ("noise_magnitude", "0.005")],
    ),
    v(
        "noise-0.02",
        "measurement noise (m, RMS)",
        0.02,
        &[("noise", "gaussian"), ("noise_magnitude", "0.02")],
    ),
    v(
        "noise-0.05",
        "measurement noise (m, RMS)",
        0.05,
        &[("noise", "gaussian"), ("noise_magnitude", "0.05")],
    ),
    v(
        "delay-1",
        "plan delay (steps)",
        1.0,
        &[("plan_delay_steps", "1")],
    ),
    v(
        "delay-5",
        "plan delay (steps)",
        5.0,
        &[("plan_delay_steps", "5")],
    ),
    v("loss-0.1", "plan loss", 0.1, &[("plan_loss", "0.1")]),
    v("loss-0.5", "plan loss", 0.5, &[("plan_loss", "0.5")]),
    Variant {
        name: "obstacle-fixed",
        knob: "obstacle",
        level: 1.0,
        set: &[],
        scenario: Scenario::Fixed,
    },
    Variant {
        name: "obstacle-crossing",
        knob: "obstacle",
        level: 2.0,
        set: &[],
        scenario: Scenario::Crossing,
    },
];

/// Flags of `swarm experiment robustness`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RobustnessArgs {
    /// Output directory (run directories go to DIR/runs/).
    #[arg(long, default_value = "results/robustness")]
    pub out: PathBuf,
    /// Swarm size n.
    #[arg(long, default_value_t = 20)]
    pub agents: usize,
    /// Number of seeds per variant (seeds 1..=K).
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    /// Simulated time per run (s).
    #[arg(long, default_value_t = 100.0)]
    pub duration: f64,
    /// Comma-separated variants, or `all`.
    #[arg(long, default_value = "all")]
    pub variants: String,
    /// Worker threads (default: the number of available cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a configuration parameter for every run (TOML key), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Do not draw the figures.
    #[arg(long)]
    pub no_figures: bool,
}

impl Default for RobustnessArgs {
    /// The same values as the flags' defaults.
    fn default() -> Self {
        RobustnessArgs {
            out: PathBuf::from("results/robustness"),
            agents: 20,
            seeds: 3,
            duration: 100.0,
            variants: "all".into(),
            jobs: None,
            set: Vec::new(),
            no_figures: false,
        }
    }
}

/// The start barycentre of a configuration.
fn barycentre(cfg: &Config) -> [f64; 3] {
    let s = swarm_sim::initial_states(cfg);
    let n = s.len().max(1) as f64;
    let mut b = [0.0; 3];
    for x in &s {
        for (bk, xk) in b.iter_mut().zip(x) {
            *bk += xk / n;
        }
    }
    b
}

/// The centre of the start grid's cell holding `p` (the grid's points are
/// at `-h + k pitch`).
fn cell_centre(cfg: &Config, p: [f64; 3]) -> [f64; 3] {
    let h = cfg.init_half_width;
    let a = cfg.init_pitch;
    p.map(|v| -h + (((v + h) / a).floor() + 0.5) * a)
}

/// The obstacles of `scenario` for the run `cfg`.
pub fn obstacles(cfg: &Config, scenario: Scenario) -> Vec<Obstacle> {
    let centre = cell_centre(cfg, barycentre(cfg));
    match scenario {
        Scenario::None => Vec::new(),
        Scenario::Fixed => vec![Obstacle {
            centre,
            radius: FIXED_RADIUS,
            velocity: [0.0; 3],
            waypoints: Vec::new(),
            speed: 0.0,
        }],
        Scenario::Crossing => {
            // Along x through the barycentre's cell, y and z at cell
            // centres: at least 0.707 m from every grid point, whatever x.
            let start = [centre[0] - CROSS_SPEED * CROSS_AT_S, centre[1], centre[2]];
            vec![Obstacle {
                centre: start,
                radius: CROSS_RADIUS,
                velocity: [CROSS_SPEED, 0.0, 0.0],
                waypoints: Vec::new(),
                speed: 0.0,
            }]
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

fn plan(args: &RobustnessArgs) -> Result<Plan, ExperimentError> {
    util::check_seeds(args.seeds)?;
    util::check_duration(args.duration)?;
    let workers = util::resolve_jobs(args.jobs)?;
    let names = util::split_list(&args.variants);
    let variants: Vec<&'static Variant> = if names == ["all"] {
        VARIANTS.iter().collect()
    } else {
        let mut out: Vec<&'static Variant> = Vec::new();
        for n in names.iter() {
            let found = VARIANTS.iter().find(|x| x.name == *n).ok_or_else(|| {
                ExperimentError::Invalid(format!(
                    "--variants: unknown variant {n:?} (expected all or some of: {})",
                    VARIANTS
                        .iter()
                        .map(|x| x.name)
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
            if out.iter().any(|x| x.name == found.name) {
                return Err(ExperimentError::Invalid(format!(
                    "--variants: {n:?} is listed twice"
                )));
            }
            out.push(found);
        }
        out
    };
    if variants.is_empty() {
        return Err(ExperimentError::Invalid(format!(
            "--variants {:?}: no variant given",
            args.variants
        )));
    }
    let base = util::base_config(&args.set)?;
    let mut jobs = Vec::new();
    for var in &variants {
        let mut vb = base.clone();
        for (k, x) in var.set {
            vb.set(k, x)
                .map_err(|e| ExperimentError::Invalid(format!("internal variant setting: {e}")))?;
        }
        for seed in 1..=args.seeds as u64 {
            let mut cfg = util::run_config(&vb, args.agents, seed, args.duration, Strategy::Dsmpc)?;
            cfg.obstacles = obstacles(&cfg, var.scenario);
            swarm_sim::validate(&cfg).map_err(|e| {
                ExperimentError::Invalid(format!("variant {} seed {seed}: {e}", var.name))
            })?;
            jobs.push(Job {
                name: run_name(var.name, seed),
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

/// What a group of runs (one variant) adds up to.
struct Row<'a> {
    var: &'a Variant,
    runs: Vec<(&'a Planned, &'a Summary)>,
}

impl Row<'_> {
    fn collisions(&self) -> u64 {
        self.runs.iter().map(|(_, s)| s.collisions).sum()
    }
    fn obstacle_collisions(&self) -> Option<u64> {
        let v: Vec<u64> = self
            .runs
            .iter()
            .filter_map(|(_, s)| s.obstacle_collisions)
            .collect();
        (!v.is_empty()).then(|| v.iter().sum())
    }
    fn min_distance(&self) -> f64 {
        self.runs
            .iter()
            .map(|(_, s)| s.min_distance_m)
            .fold(f64::INFINITY, f64::min)
    }
    fn min_clearance(&self) -> Option<f64> {
        let v: Vec<f64> = self
            .runs
            .iter()
            .filter_map(|(_, s)| s.min_obstacle_clearance_m)
            .collect();
        (!v.is_empty()).then(|| v.iter().copied().fold(f64::INFINITY, f64::min))
    }
    fn safe(&self) -> bool {
        self.collisions() == 0 && self.obstacle_collisions().unwrap_or(0) == 0
    }
}

/// Run the study under the given control (stop flag, progress, step hook).
pub fn run(args: &RobustnessArgs, ctl: &Control) -> Result<(), ExperimentError> {
    let plan = plan(args)?;
    let (stats, summaries) = runner::execute_and_read(&plan.planned, plan.workers, ctl)?;
    let out = &args.out;
    let per = args.seeds;
    let names: Vec<&str> = plan.variants.iter().map(|v| v.name).collect();
    util::write_variant_runs_csv(
        &out.join("robustness_runs.csv"),
        &names,
        per,
        &plan.planned,
        &summaries,
    )?;
    let rows: Vec<Row> = plan
        .variants
        .iter()
        .enumerate()
        .map(|(k, var)| {
            let r = k * per..(k + 1) * per;
            Row {
                var,
                runs: plan.planned[r.clone()].iter().zip(&summaries[r]).collect(),
            }
        })
        .collect();
    let o = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
    let mut csv = String::from(
        "variant,knob,level,runs,mu_a_mean,mu_p_mean,runs_aggregated,time_to_aggregate_mean_s,\
         collisions,min_distance_m,obstacle_collisions,min_obstacle_clearance_m,infeasible_solves\n",
    );
    for r in &rows {
        let s: Vec<&Summary> = r.runs.iter().map(|(_, s)| *s).collect();
        let tta: Vec<f64> = s.iter().filter_map(|x| x.time_to_aggregate_s).collect();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.var.name,
            util::csv_text(r.var.knob),
            r.var.level,
            s.len(),
            o(mean(s.iter().map(|x| x.mu_a))),
            o(mean(s.iter().map(|x| x.mu_p))),
            tta.len(),
            o(mean(tta.iter().copied())),
            r.collisions(),
            r.min_distance(),
            r.obstacle_collisions()
                .map(|v| v.to_string())
                .unwrap_or_default(),
            o(r.min_clearance()),
            s.iter().map(|x| x.infeasible_solves).sum::<u64>(),
        );
    }
    util::write_atomic(&out.join("robustness.csv"), &csv)?;
    let (fig_lines, fig_err) = if args.no_figures {
        (vec!["(figures not drawn: --no-figures)".to_string()], None)
    } else {
        let v: Vec<(String, Vec<PathBuf>)> = rows
            .iter()
            .map(|r| {
                (
                    r.var.name.to_string(),
                    r.runs.iter().map(|(p, _)| p.dir.clone()).collect(),
                )
            })
            .collect();
        let opt = summaries.iter().find_map(|s| s.mu_p_opt);
        crate::figures::robustness_figures(out, &v, opt)
    };
    let md = markdown(args, &plan, &rows, &summaries, &stats, &fig_lines);
    util::write_atomic(&out.join("robustness.md"), &md)?;
    if let Some(e) = fig_err {
        return Err(ExperimentError::Failed(format!(
            "tables written, but a figure failed: {e}"
        )));
    }
    Ok(())
}

fn changes(var: &Variant) -> String {
    let mut parts: Vec<String> = var.set.iter().map(|(k, x)| format!("{k}={x}")).collect();
    match var.scenario {
        Scenario::None => {}
        Scenario::Fixed => parts.push(format!(
            "fixed sphere r = {FIXED_RADIUS} m at the start barycentre's grid cell"
        )),
        Scenario::Crossing => parts.push(format!(
            "sphere r = {CROSS_RADIUS} m crossing at {CROSS_SPEED} m/s through the start barycentre's cell at t = {CROSS_AT_S} s"
        )),
    }
    if parts.is_empty() {
        "(none)".into()
    } else {
        parts.join(" ")
    }
}

/// Each knob's envelope: the largest level whose runs all had no collision
/// of either kind, and the smallest level with one (if any).
fn envelopes(rows: &[Row]) -> Vec<String> {
    let mut knobs: Vec<&str> = Vec::new();
    for r in rows {
        if r.var.knob != "none" && !knobs.contains(&r.var.knob) {
            knobs.push(r.var.knob);
        }
    }
    knobs
        .iter()
        .map(|k| {
            let mut levels: Vec<&Row> = rows.iter().filter(|r| r.var.knob == *k).collect();
            levels.sort_by(|a, b| a.var.level.total_cmp(&b.var.level));
            let first_bad = levels.iter().position(|r| !r.safe());
            let held = match first_bad {
                Some(0) => "no level".to_string(),
                Some(i) => levels[i - 1].var.name.to_string(),
                None => levels.last().map_or("-".into(), |r| r.var.name.to_string()),
            };
            let broke = first_bad.map_or("none of the levels run".to_string(), |i| {
                let r = levels[i];
                format!(
                    "`{}` ({} agent collision step(s), {} obstacle collision step(s), smallest distance {} m)",
                    r.var.name,
                    r.collisions(),
                    r.obstacle_collisions().unwrap_or(0),
                    g(r.min_distance())
                )
            });
            format!("- {k}: no collision up to `{held}`; collisions first at {broke}.")
        })
        .collect()
}

fn markdown(
    args: &RobustnessArgs,
    plan: &Plan,
    rows: &[Row],
    all: &[Summary],
    stats: &runner::ExecStats,
    fig_lines: &[String],
) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Robustness — disturbances, noise, network, obstacles (dSMPC, n = {}, {} seed(s), {} s)\n",
        args.agents, args.seeds, args.duration
    );
    md.push_str(
        "Each variant is the default configuration with one knob turned (`docs/robustness.md`). \
         Collisions are recorded states with two agents within dlow (agent) or an agent within an \
         obstacle's radius + dlow / 2 (obstacle), summed over the runs; distances are the \
         smallest over the runs.\n\n",
    );
    md.push_str("| variant | change | runs | μa (end) | μp (end) | time to μa = 1 (s) | collisions | min distance (m) | obstacle collisions | min clearance (m) | infeasible solves |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let s: Vec<&Summary> = r.runs.iter().map(|(_, s)| *s).collect();
        let tta: Vec<Option<f64>> = s.iter().map(|x| x.time_to_aggregate_s).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.var.name,
            changes(r.var),
            s.len(),
            go(mean(s.iter().map(|x| x.mu_a))),
            go(mean(s.iter().map(|x| x.mu_p))),
            util::time_to_aggregate_cell(&tta),
            r.collisions(),
            g(r.min_distance()),
            r.obstacle_collisions()
                .map_or("-".into(), |v| v.to_string()),
            r.min_clearance().map_or("-".into(), g),
            s.iter().map(|x| x.infeasible_solves).sum::<u64>(),
        );
    }
    md.push_str("\n## Envelope\n\n");
    for line in envelopes(rows) {
        md.push_str(&line);
        md.push('\n');
    }
    md.push_str("\n## Settings\n\n");
    let _ = writeln!(
        md,
        "- dSMPC, n = {}, seeds 1..={}, {} s per run ({} steps); default configuration otherwise",
        args.agents,
        args.seeds,
        args.duration,
        plan.planned.first().map(|p| p.job.cfg.steps()).unwrap_or(0)
    );
    let _ = writeln!(
        md,
        "- configuration overrides: {}",
        report::sets_line(&args.set)
    );
    let total_wall: f64 = all.iter().map(|s| s.wall_time_s).sum();
    let _ = writeln!(
        md,
        "- compute: sum of the runs' wall times {} s; this invocation computed {} run(s) in {} s \
         ({} reused), {} in parallel",
        g(total_wall),
        stats.ran,
        g(stats.wall_s),
        stats.skipped,
        plan.workers
    );
    report::push_provenance(
        &mut md,
        "Per-variant values: `robustness.csv`; per run: `robustness_runs.csv`.",
        fig_lines,
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        a: RobustnessArgs,
    }

    #[test]
    fn defaults_match_flags() {
        let c = Cli::try_parse_from(["x"]).unwrap();
        assert_eq!(c.a, RobustnessArgs::default());
    }

    #[test]
    fn every_variant_is_a_valid_configuration_and_obstacles_clear_the_start() {
        let a = RobustnessArgs {
            out: std::env::temp_dir().join("swarm-exp-robustness-never-written"),
            seeds: 10,
            ..Default::default()
        };
        let p = plan(&a).unwrap();
        assert_eq!(p.planned.len(), VARIANTS.len() * 10);
        let crossing = p
            .planned
            .iter()
            .find(|x| x.job.name == "obstacle-crossing-seed3")
            .unwrap();
        assert_eq!(crossing.job.cfg.obstacles.len(), 1);
        let o = &crossing.job.cfg.obstacles[0];
        // It passes the start barycentre's cell at CROSS_AT_S.
        let b = cell_centre(&crossing.job.cfg, barycentre(&crossing.job.cfg));
        let x = o.centre[0] + o.velocity[0] * CROSS_AT_S;
        assert!((x - b[0]).abs() < 1e-9);
        assert!(!a.out.exists());
    }

    #[test]
    fn unknown_variants_are_refused() {
        let a = RobustnessArgs {
            variants: "baseline,bogus".into(),
            ..Default::default()
        };
        assert!(matches!(plan(&a), Err(ExperimentError::Invalid(m)) if m.contains("bogus")));
    }
}
