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
use crate::runner::{self, Control, Job, Planned, RunSettings};
use crate::util::{self, g, go, mean};
use crate::ExperimentError;
use std::fmt::Write as _;
use std::path::PathBuf;
use swarm_config::{Config, Obstacle, Strategy};
use swarm_output::Summary;

/// The obstacle scenarios a variant can add.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Scenario {
    /// No obstacle.
    None,
    /// A fixed sphere in the start grid's cell that holds the start
    /// barycentre (centred in the cell, so it clears every grid point).
    Fixed,
    /// A sphere that crosses the packed swarm at this speed (m/s) along x,
    /// aimed at the barycentre the same run without it has at
    /// [`CROSS_AT_S`] (simulated first: until the obstacle comes within
    /// reach the two runs are the same, so it meets the swarm where it is).
    Crossing(f64),
}

/// Radius of the fixed obstacle (m): a cell centre is 0.866 m from every
/// grid point, so it clears them with the default margin.
pub const FIXED_RADIUS: f64 = 0.6;
/// Radius of the crossing obstacle (m).
pub const CROSS_RADIUS: f64 = 0.4;
/// Speed of the slow crossing obstacle (m/s), below the slowest escape of
/// an agent (`vbar / sqrt 3`, 0.058 m/s): the swarm can also get out of
/// its way by moving ahead of it.
pub const CROSS_SPEED: f64 = 0.05;
/// Speed of the fast crossing obstacle (m/s), above `vbar`: nothing can
/// stay ahead of it, so the swarm must part for it.
pub const CROSS_SPEED_FAST: f64 = 0.15;
/// When the crossing obstacle passes the swarm's barycentre (s): late
/// enough that a 20-agent swarm has packed (μp settles 65-75 s after the
/// start) before the obstacle's first contact (~2.4 m, ~48 s, before).
pub const CROSS_AT_S: f64 = 130.0;
/// Shortest run of the crossing variant (s): the obstacle has left the
/// swarm ~50 s after [`CROSS_AT_S`], and the re-packing is watched for
/// [`REPACK_WINDOW_S`] after that.
pub const CROSS_DURATION_S: f64 = 240.0;
/// An agent is in contact with the crossing obstacle while its clearance
/// (distance to the surface) is below `dbar` (m are those of the config).
/// The re-packing time is counted from the end of the last contact.
pub const REPACK_WINDOW_S: f64 = 30.0;
/// "Re-packed": μp back within this fraction of its value before contact.
pub const REPACK_TOLERANCE: f64 = 0.10;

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
    /// Shortest simulated time of its runs (s; 0: `--duration`).
    pub min_duration_s: f64,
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
        min_duration_s: 0.0,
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
    // Beyond the envelope: where collisions first appear.
    v(
        "gust-0.15",
        "gust (m/s)",
        0.15,
        &[("disturbance", "gust"), ("disturbance_magnitude", "0.15")],
    ),
    v(
        "gust-0.2",
        "gust (m/s)",
        0.2,
        &[("disturbance", "gust"), ("disturbance_magnitude", "0.2")],
    ),
    v(
        "uniform-0.1",
        "uniform disturbance (m/s)",
        0.1,
        &[("disturbance", "uniform"), ("disturbance_magnitude", "0.1")],
    ),
    v(
        "uniform-1",
        "uniform disturbance (m/s)",
        1.0,
        &[("disturbance", "uniform"), ("disturbance_magnitude", "1")],
    ),
    v(
        "uniform-3",
        "uniform disturbance (m/s)",
        3.0,
        &[("disturbance", "uniform"), ("disturbance_magnitude", "3")],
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
        "noise-0.1",
        "measurement noise (m, RMS)",
        0.1,
        &[("noise", "gaussian"), ("noise_magnitude", "0.1")],
    ),
    v(
        "noise-0.2",
        "measurement noise (m, RMS)",
        0.2,
        &[("noise", "gaussian"), ("noise_magnitude", "0.2")],
    ),
    v(
        "noise-0.4",
        "measurement noise (m, RMS)",
        0.4,
        &[("noise", "gaussian"), ("noise_magnitude", "0.4")],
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
    v(
        "delay-20",
        "plan delay (steps)",
        20.0,
        &[("plan_delay_steps", "20")],
    ),
    v("loss-0.1", "plan loss", 0.1, &[("plan_loss", "0.1")]),
    v("loss-0.5", "plan loss", 0.5, &[("plan_loss", "0.5")]),
    v("loss-0.9", "plan loss", 0.9, &[("plan_loss", "0.9")]),
    Variant {
        name: "obstacle-fixed",
        knob: "obstacle",
        level: 1.0,
        set: &[],
        scenario: Scenario::Fixed,
        min_duration_s: 0.0,
    },
    Variant {
        name: "obstacle-crossing",
        knob: "obstacle",
        level: 2.0,
        set: &[],
        scenario: Scenario::Crossing(CROSS_SPEED),
        min_duration_s: CROSS_DURATION_S,
    },
    Variant {
        name: "obstacle-crossing-fast",
        knob: "obstacle",
        level: 3.0,
        set: &[],
        scenario: Scenario::Crossing(CROSS_SPEED_FAST),
        min_duration_s: CROSS_DURATION_S,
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
    #[command(flatten)]
    pub runs: RunSettings,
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
            runs: RunSettings::default(),
            no_figures: false,
        }
    }
}

/// The mean position of `states` (each term divided by n, in index order).
fn mean_position(states: &[swarm_model::State]) -> [f64; 3] {
    let n = states.len().max(1) as f64;
    let mut b = [0.0; 3];
    for x in states {
        for (bk, xk) in b.iter_mut().zip(x) {
            *bk += xk / n;
        }
    }
    b
}

/// The start barycentre of a configuration.
fn barycentre(cfg: &Config) -> [f64; 3] {
    mean_position(&swarm_sim::initial_states(cfg))
}

/// The centre of the start grid's cell holding `p` (the grid's points are
/// at `-h + k pitch`).
fn cell_centre(cfg: &Config, p: [f64; 3]) -> [f64; 3] {
    let h = cfg.init_half_width;
    let a = cfg.init_pitch;
    p.map(|v| -h + (((v + h) / a).floor() + 0.5) * a)
}

/// The barycentre of the run `cfg` (without obstacles) at time `t_s`.
fn barycentre_at(cfg: &Config, t_s: f64) -> Result<[f64; 3], ExperimentError> {
    let mut sim = swarm_sim::Simulation::new(cfg);
    let steps = (t_s / cfg.dt).round() as u64;
    for _ in 0..steps {
        let o = sim
            .plan(&mut |_, _| {})
            .map_err(|e| ExperimentError::Failed(format!("aiming the crossing obstacle: {e}")))?;
        sim.apply(&o);
    }
    Ok(mean_position(sim.states()))
}

/// The obstacles of `scenario` for the run `cfg`.
pub fn obstacles(cfg: &Config, scenario: Scenario) -> Result<Vec<Obstacle>, ExperimentError> {
    Ok(match scenario {
        Scenario::None => Vec::new(),
        Scenario::Fixed => vec![Obstacle {
            centre: cell_centre(cfg, barycentre(cfg)),
            radius: FIXED_RADIUS,
            velocity: [0.0; 3],
            waypoints: Vec::new(),
            speed: 0.0,
        }],
        Scenario::Crossing(speed) => {
            // Along x towards the start grid's centre: it starts
            // speed * CROSS_AT_S (6.5 m for the slow one) beyond the packed swarm, on
            // its side of the grid, so outside the start grid and clear of
            // the agents while they gather (`swarm_sim::validate` refuses
            // one that overlaps the start).
            let aim = barycentre_at(cfg, CROSS_AT_S)?;
            let side = if aim[0] >= 0.0 { 1.0 } else { -1.0 };
            let start = [aim[0] + side * speed * CROSS_AT_S, aim[1], aim[2]];
            vec![Obstacle {
                centre: start,
                radius: CROSS_RADIUS,
                velocity: [-side * speed, 0.0, 0.0],
                waypoints: Vec::new(),
                speed: 0.0,
            }]
        }
    })
}

/// What a crossing obstacle did to the packing of one run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Repack {
    /// First and last recorded time (s) an agent was within `dbar` of the
    /// obstacle's surface; None: it never came that close.
    pub contact_s: Option<(f64, f64)>,
    /// Mean μp over the [`REPACK_BEFORE_S`] before the first contact.
    pub mu_p_before: f64,
    /// Seconds from the end of the last contact until μp is back within
    /// [`REPACK_TOLERANCE`] of `mu_p_before`; None: not within the run.
    pub back_after_s: Option<f64>,
    /// Still in contact at the last recorded state: the obstacle did not
    /// get through (it pushes the swarm ahead of it).
    pub in_contact_at_end: bool,
}

/// The window before the first contact whose mean μp is "before" (s).
pub const REPACK_BEFORE_S: f64 = 5.0;

impl Repack {
    /// Whether the obstacle got through and the swarm was back within
    /// [`REPACK_WINDOW_S`] after it.
    pub fn within_window(&self) -> bool {
        self.back_after_s.is_some_and(|t| t <= REPACK_WINDOW_S)
    }

    /// The outcome in words (the study's table).
    pub fn outcome(&self) -> String {
        match (self.contact_s, self.back_after_s) {
            (None, _) => "no contact".into(),
            _ if self.in_contact_at_end => {
                "not through: still in contact at the end (it pushes the swarm ahead)".into()
            }
            (_, Some(t)) => format!("back after {} s", crate::util::g(t)),
            (_, None) => "through, not back within the run".into(),
        }
    }
}

/// The crossing's contact and re-packing from a run's `trajectory.bin`
/// (the agents' states) and `metrics.csv` (μp per step), with the
/// obstacle where `cfg` puts it at each step.
pub fn repack_of(states: &[Vec<[f64; 3]>], mu_p: &[f64], cfg: &Config) -> Repack {
    let mut obs = Vec::new();
    let mut contact: Option<(usize, usize)> = None;
    for (k, pos) in states.iter().enumerate() {
        swarm_sim::obstacles_at(cfg, k as u64, &mut obs);
        let near = obs.iter().any(|o| {
            pos.iter()
                .any(|p| swarm_model::distance(p, &o.centre) - o.radius < cfg.dbar)
        });
        if near {
            contact = Some(contact.map_or((k, k), |(a, _)| (a, k)));
        }
    }
    let dt = cfg.dt;
    let Some((k_in, k_out)) = contact else {
        return Repack {
            contact_s: None,
            mu_p_before: mu_p.last().copied().unwrap_or(0.0),
            back_after_s: None,
            in_contact_at_end: false,
        };
    };
    let window = ((REPACK_BEFORE_S / dt).round() as usize).max(1);
    let before = &mu_p[k_in.saturating_sub(window)..k_in.max(1).min(mu_p.len())];
    let mu_p_before = mean(before.iter().copied()).unwrap_or(0.0);
    let back = (k_out..mu_p.len())
        .find(|&k| (mu_p[k] - mu_p_before).abs() <= REPACK_TOLERANCE * mu_p_before)
        .map(|k| (k - k_out) as f64 * dt);
    Repack {
        contact_s: Some((k_in as f64 * dt, k_out as f64 * dt)),
        mu_p_before,
        back_after_s: back.filter(|_| k_out + 1 < states.len()),
        in_contact_at_end: k_out + 1 == states.len(),
    }
}

/// [`repack_of`] from the files of the run directory `dir`.
fn repack_in(dir: &std::path::Path, cfg: &Config) -> Result<Repack, ExperimentError> {
    let failed = |what: &str, e: std::io::Error| {
        ExperimentError::Failed(format!("{}: {what}: {e}", dir.display()))
    };
    let t = swarm_output::Trajectory::read(&dir.join("trajectory.bin"))
        .map_err(|e| failed("trajectory.bin", e))?;
    let rows = swarm_output::read_metrics(&dir.join("metrics.csv"))
        .map_err(|e| failed("metrics.csv", e))?;
    let states: Vec<Vec<[f64; 3]>> = (0..t.recorded_states())
        .map(|k| {
            (0..t.n_agents)
                .filter_map(|i| t.state(k, i).map(swarm_model::position))
                .collect()
        })
        .collect();
    let mu_p: Vec<f64> = rows.iter().map(|r| r.mu_p).collect();
    Ok(repack_of(&states, &mu_p, cfg))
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
    let workers = util::resolve_jobs(args.runs.jobs)?;
    let variants = util::pick_variants(&args.variants, VARIANTS, |v| v.name)?;
    let base = util::base_config(&args.runs.set)?;
    let mut jobs = Vec::new();
    for var in &variants {
        let mut vb = base.clone();
        util::apply_settings(&mut vb, var.set)?;
        for seed in 1..=args.seeds as u64 {
            let duration = args.duration.max(var.min_duration_s);
            let mut cfg = util::run_config(&vb, args.agents, seed, duration, Strategy::Dsmpc)?;
            cfg.obstacles = obstacles(&cfg, var.scenario)?;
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
    /// The crossing variant's re-packing, per run (empty for the others).
    repacks: Vec<Repack>,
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
            let runs: Vec<(&Planned, &Summary)> =
                plan.planned[r.clone()].iter().zip(&summaries[r]).collect();
            let repacks = match var.scenario {
                Scenario::Crossing(_) => runs
                    .iter()
                    .map(|(p, _)| repack_in(&p.dir, &p.job.cfg))
                    .collect::<Result<Vec<_>, _>>()?,
                _ => Vec::new(),
            };
            Ok(Row { var, runs, repacks })
        })
        .collect::<Result<_, ExperimentError>>()?;
    let o = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
    let mut csv = String::from(
        "variant,knob,level,runs,mu_a_mean,mu_p_mean,runs_aggregated,time_to_aggregate_mean_s,\
         collisions,min_distance_m,obstacle_collisions,min_obstacle_clearance_m,infeasible_solves,\
         repacked_runs,repack_time_max_s\n",
    );
    for r in &rows {
        let s: Vec<&Summary> = r.runs.iter().map(|(_, s)| *s).collect();
        let tta: Vec<f64> = s.iter().filter_map(|x| x.time_to_aggregate_s).collect();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
            if r.repacks.is_empty() {
                String::new()
            } else {
                r.repacks
                    .iter()
                    .filter(|x| x.within_window())
                    .count()
                    .to_string()
            },
            o(repack_max(&r.repacks)),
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

/// The longest re-packing time of the runs (None: none, or one never
/// re-packed).
fn repack_max(r: &[Repack]) -> Option<f64> {
    let t: Option<Vec<f64>> = r.iter().map(|x| x.back_after_s).collect();
    t.filter(|v| !v.is_empty())
        .map(|v| v.into_iter().fold(0.0, f64::max))
}

fn changes(var: &Variant) -> String {
    let mut parts: Vec<String> = var.set.iter().map(|(k, x)| format!("{k}={x}")).collect();
    match var.scenario {
        Scenario::None => {}
        Scenario::Fixed => parts.push(format!(
            "fixed sphere r = {FIXED_RADIUS} m at the start barycentre's grid cell"
        )),
        Scenario::Crossing(speed) => parts.push(format!(
            "sphere r = {CROSS_RADIUS} m crossing at {speed} m/s along x through the barycentre the swarm has without it at t = {CROSS_AT_S} s"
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
    for r in rows.iter().filter(|r| !r.repacks.is_empty()) {
        let _ = writeln!(
            md,
            "\n## Re-packing after `{}`\n\nContact: an agent within dbar of the obstacle's \
             surface. μp before: the mean over the {REPACK_BEFORE_S} s before the first contact. \
             Back: the first time after the last contact that μp is within {}% of it (the \
             issue's criterion: within {REPACK_WINDOW_S} s).\n\n\
             | run | contact (s) | μp before | μp at the end | outcome |\n|---|---|---|---|---|",
            r.var.name,
            REPACK_TOLERANCE * 100.0
        );
        for ((p, s), x) in r.runs.iter().zip(&r.repacks) {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                p.job.name,
                x.contact_s
                    .map_or("none".into(), |(a, b)| format!("{} – {}", g(a), g(b))),
                g(x.mu_p_before),
                g(s.mu_p),
                x.outcome(),
            );
        }
    }
    md.push_str("\n## Settings\n\n");
    let _ = writeln!(
        md,
        "- dSMPC, n = {}, seeds 1..={}, {} s per run ({} steps; `obstacle-crossing` at least {} s); \
         default configuration otherwise",
        args.agents,
        args.seeds,
        args.duration,
        plan.planned.first().map(|p| p.job.cfg.steps()).unwrap_or(0),
        CROSS_DURATION_S
    );
    let _ = writeln!(
        md,
        "- configuration overrides: {}",
        report::sets_line(&args.runs.set)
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
            seeds: 3,
            ..Default::default()
        };
        let p = plan(&a).unwrap();
        assert_eq!(p.planned.len(), VARIANTS.len() * 3);
        let crossing = p
            .planned
            .iter()
            .find(|x| x.job.name == "obstacle-crossing-seed3")
            .unwrap();
        assert_eq!(crossing.job.cfg.obstacles.len(), 1);
        let o = &crossing.job.cfg.obstacles[0];
        // It passes the barycentre of the run without it at CROSS_AT_S.
        let mut alone = crossing.job.cfg.clone();
        alone.obstacles.clear();
        let b = barycentre_at(&alone, CROSS_AT_S).unwrap();
        let at = [0, 1, 2].map(|i| o.centre[i] + o.velocity[i] * CROSS_AT_S);
        assert!(swarm_model::distance(&at, &b) < 1e-9, "{at:?} {b:?}");
        assert!(!a.out.exists());
    }

    #[test]
    fn repacking_is_timed_from_the_last_contact() {
        // One agent at x = 10; a sphere of radius 0.4 moving along x at
        // 1 m/s from the origin: in contact while |10 - t| - 0.4 < dbar.
        let cfg = Config {
            obstacles: vec![Obstacle {
                centre: [0.0; 3],
                radius: 0.4,
                velocity: [1.0, 0.0, 0.0],
                waypoints: Vec::new(),
                speed: 0.0,
            }],
            ..Config::default()
        };
        let dt = cfg.dt;
        let steps = (30.0 / dt) as usize;
        let states = vec![vec![[10.0, 0.0, 0.0]]; steps];
        let t = |k: usize| k as f64 * dt;
        let touching = |k: usize| (10.0 - t(k)).abs() - 0.4 < cfg.dbar;
        let k_in = (0..steps).find(|&k| touching(k)).unwrap();
        let k_out = (0..steps).rev().find(|&k| touching(k)).unwrap();
        // Packed at 0.5 before, 0.3 while crossed and for 20 steps after,
        // then 0.46 (within 10 % of 0.5).
        let mu_p: Vec<f64> = (0..steps)
            .map(|k| match k {
                k if k < k_in => 0.5,
                k if k < k_out + 20 => 0.3,
                _ => 0.46,
            })
            .collect();
        let r = repack_of(&states, &mu_p, &cfg);
        assert_eq!(r.contact_s, Some((t(k_in), t(k_out))));
        assert_eq!(r.mu_p_before, 0.5);
        assert!((r.back_after_s.unwrap() - 20.0 * dt).abs() < 1e-12);
        assert!(r.within_window());
        // Never back: none, and not within the window.
        let low: Vec<f64> = (0..steps)
            .map(|k| if k < k_in { 0.5 } else { 0.3 })
            .collect();
        let r = repack_of(&states, &low, &cfg);
        assert_eq!(r.back_after_s, None);
        assert!(!r.within_window());
        assert!(!r.in_contact_at_end);
        // Contact until the end: not through, whatever μp does.
        let stuck = &states[..k_out];
        let r = repack_of(stuck, &mu_p[..k_out], &cfg);
        assert!(r.in_contact_at_end);
        assert_eq!(r.back_after_s, None);
        assert!(r.outcome().starts_with("not through"), "{}", r.outcome());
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
