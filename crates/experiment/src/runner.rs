//! Running a batch of simulations on worker threads, resumably.
//!
//! A [`Job`] is one run: a name (its directory `DIR/runs/NAME`) and a
//! validated configuration. [`prepare`] checks, before anything is written,
//! that every existing `DIR/runs/NAME` is a finished run of exactly that
//! configuration (then it is skipped) or absent; [`execute`] runs the rest
//! on worker threads with progress bars. Each run is written by
//! [`swarm_sim::run`], which writes `NAME.partial` and renames it when the
//! run is complete, so an interrupted run leaves nothing behind.

use crate::ExperimentError;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};
use swarm_config::Config;
use swarm_output::{read_summary, Summary};
use swarm_sim::{SimError, SimOptions};

/// `--jobs` and `--set`, the same in every study but `packing`: how many
/// runs go at once and what every run's configuration starts from.
#[derive(clap::Args, Debug, Clone, Default, PartialEq)]
pub struct RunSettings {
    /// Worker threads (default: the number of available cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a configuration parameter for every run (TOML key), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// A per-step hook: (run name, steps done, total steps).
pub type StepHook<'a> = dyn Fn(&str, u64, u64) + Sync + 'a;

/// How a study is driven: the stop flag, whether to draw progress, and an
/// optional per-step hook (tests use it to interrupt a run part-way).
pub struct Control<'a> {
    /// Set it to stop: running simulations are abandoned (nothing half
    /// written is left), no new one starts, and the study returns
    /// [`ExperimentError::Failed`] saying it was interrupted.
    pub stop: &'a AtomicBool,
    /// Draw progress bars (on a terminal) or one line per finished run (otherwise).
    pub progress: bool,
    /// Called after every simulated step with (run name, steps done, total).
    pub on_step: Option<&'a StepHook<'a>>,
}

impl Control<'static> {
    /// How the `swarm experiment` commands drive a study: stopped by Ctrl-C
    /// ([`ctrlc_stop_flag`]), with progress, no step hook.
    pub fn interactive() -> Self {
        Control {
            stop: ctrlc_stop_flag(),
            progress: true,
            on_step: None,
        }
    }
}

/// The process-wide stop flag, set by Ctrl-C (the handler is installed once).
/// A second Ctrl-C exits at once with status 130.
pub fn ctrlc_stop_flag() -> &'static AtomicBool {
    static STOP: AtomicBool = AtomicBool::new(false);
    static INSTALLED: OnceLock<()> = OnceLock::new();
    INSTALLED.get_or_init(|| {
        let r = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!(
                "\ninterrupt: stopping; finished runs are kept, re-run the same command to resume \
                 (Ctrl-C again to quit at once)"
            );
        });
        if let Err(e) = r {
            tracing::warn!("cannot install the Ctrl-C handler: {e}");
        }
    });
    &STOP
}

enum RunFailure {
    Interrupted,
    Other(String),
}

/// One run of a study.
#[derive(Clone, Debug)]
pub struct Job {
    /// Directory name under `DIR/runs/`.
    pub name: String,
    /// The validated configuration.
    pub cfg: Config,
    /// Run it as a real multi-process swarm (`swarm run`, lockstep) instead of
    /// in the single-process simulator: solve times are then measured inside
    /// the agent processes.
    pub processes: bool,
}

/// Run one job as `swarm run` (the `swarm` executable beside this one, or
/// `SWARM_EXE`), lockstep, writing its run directory.
fn run_in_processes(cfg: &Config, dir: &Path) -> Result<Summary, String> {
    let exe = match std::env::var_os("SWARM_EXE") {
        Some(p) => PathBuf::from(p),
        None => std::env::current_exe()
            .map_err(|e| format!("cannot find the swarm executable: {e}"))?
            .with_file_name("swarm"),
    };
    let cfg_file = dir.with_file_name(format!(
        "{}.config.toml",
        dir.file_name()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default()
    ));
    std::fs::write(&cfg_file, cfg.to_toml_string())
        .map_err(|e| format!("{}: {e}", cfg_file.display()))?;
    let status = std::process::Command::new(&exe)
        .args([
            "run",
            "--clock",
            "lockstep",
            "--no-plots",
            "--quiet",
            "--config",
        ])
        .arg(&cfg_file)
        .arg("--out")
        .arg(dir)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()));
    let _ = std::fs::remove_file(&cfg_file);
    let status = status?;
    if !status.success() {
        return Err(format!("swarm run failed ({status})"));
    }
    swarm_output::read_summary(&dir.join("summary.json")).map_err(|e| e.to_string())
}

/// A job with its directory and whether it is already finished.
#[derive(Clone, Debug)]
pub struct Planned {
    /// The job.
    pub job: Job,
    /// `DIR/runs/NAME`.
    pub dir: PathBuf,
    /// `summary.json` exists (and the configuration matches).
    pub done: bool,
}

/// Check the output directory and every job's run directory without writing.
pub fn prepare(out: &Path, jobs: Vec<Job>) -> Result<Vec<Planned>, ExperimentError> {
    if out.exists() && !out.is_dir() {
        return Err(ExperimentError::Invalid(format!(
            "--out {}: exists and is not a directory",
            out.display()
        )));
    }
    let runs = out.join("runs");
    if runs.exists() && !runs.is_dir() {
        return Err(ExperimentError::Invalid(format!(
            "{}: exists and is not a directory",
            runs.display()
        )));
    }
    let mut seen = std::collections::HashSet::new();
    let mut planned = Vec::with_capacity(jobs.len());
    for job in jobs {
        if !seen.insert(job.name.clone()) {
            return Err(ExperimentError::Invalid(format!(
                "run {} is listed twice",
                job.name
            )));
        }
        let dir = runs.join(&job.name);
        let done = dir.join("summary.json").is_file();
        if done {
            check_same_config(&dir, &job.cfg)?;
        } else {
            swarm_output::check_target(&dir)
                .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
        }
        planned.push(Planned { job, dir, done });
    }
    Ok(planned)
}

/// A finished run may be reused only if it was made with the same configuration.
fn check_same_config(dir: &Path, cfg: &Config) -> Result<(), ExperimentError> {
    let path = dir.join("config.toml");
    let found = Config::from_toml_file(&path).map_err(|e| {
        ExperimentError::Invalid(format!(
            "{}: finished run without a readable configuration ({e}); remove it or use another --out",
            dir.display()
        ))
    })?;
    missing_keys(&path, cfg)?;
    if &found != cfg {
        let want = cfg.to_toml_string();
        let have = found.to_toml_string();
        let diff: Vec<String> = want
            .lines()
            .zip(have.lines())
            .filter(|(a, b)| a != b)
            .map(|(a, b)| format!("asked `{a}`, found `{b}`"))
            .collect();
        return Err(ExperimentError::Invalid(format!(
            "{} holds a finished run of a different configuration ({}); \
             use another --out or remove that directory",
            dir.display(),
            diff.join("; ")
        )));
    }
    Ok(())
}

/// A configuration file written before a key existed reads back with that key's
/// *current* default, so it can compare equal to a configuration it was not run
/// with (a run made before `far_field_norm` existed flew the unnormalised far
/// field). Such a run is refused rather than reused.
fn missing_keys(path: &Path, cfg: &Config) -> Result<(), ExperimentError> {
    let unreadable = |e: String| {
        ExperimentError::Invalid(format!(
            "{}: unreadable configuration ({e}); remove that run or use another --out",
            path.display()
        ))
    };
    let text = std::fs::read_to_string(path).map_err(|e| unreadable(e.to_string()))?;
    let have: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| unreadable(e.to_string()))?;
    let want: toml::Table = cfg
        .to_toml_string()
        .parse()
        .map_err(|e: toml::de::Error| unreadable(e.to_string()))?;
    let missing: Vec<&str> = want
        .keys()
        .filter(|k| !have.contains_key(*k))
        .map(String::as_str)
        .collect();
    if missing.is_empty() {
        return Ok(());
    }
    Err(ExperimentError::Invalid(format!(
        "{} holds a finished run made by an older version (its config.toml has no `{}`); \
         remove that directory or use another --out",
        path.parent().unwrap_or(path).display(),
        missing.join("`, `")
    )))
}

/// What [`execute`] did.
#[derive(Clone, Debug, Default)]
pub struct ExecStats {
    /// Runs computed now.
    pub ran: usize,
    /// Runs found finished and skipped.
    pub skipped: usize,
    /// Wall time of this invocation's runs (s).
    pub wall_s: f64,
}

fn fmt_dur(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// Run every job that is not done on `workers` threads.
pub fn execute(
    planned: &[Planned],
    workers: usize,
    ctl: &Control,
) -> Result<ExecStats, ExperimentError> {
    let pending: Vec<&Planned> = planned.iter().filter(|p| !p.done).collect();
    let skipped = planned.len() - pending.len();
    let started = Instant::now();
    if pending.is_empty() {
        return Ok(ExecStats {
            ran: 0,
            skipped,
            wall_s: 0.0,
        });
    }
    let tty = std::io::stderr().is_terminal();
    let bars = ctl.progress && tty;
    let mp = MultiProgress::with_draw_target(if bars {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let total_steps: u64 = pending.iter().map(|p| p.job.cfg.steps()).sum();
    let overall = mp.add(ProgressBar::new(pending.len() as u64));
    overall.set_style(
        ProgressStyle::with_template(
            "{prefix:>8} [{elapsed_precise}] {wide_bar} {pos}/{len} runs, ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    overall.set_prefix("overall");
    if skipped > 0 {
        overall.set_message(format!("({skipped} already done)"));
    }
    if bars {
        overall.enable_steady_tick(Duration::from_millis(500));
    }
    let log = |line: String| {
        if bars {
            mp.suspend(|| eprintln!("{line}"));
        } else if ctl.progress {
            eprintln!("{line}");
        }
    };
    log(format!(
        "{} runs to compute ({} already done), {} steps, {} worker(s)",
        pending.len(),
        skipped,
        total_steps,
        workers.min(pending.len())
    ));

    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let steps_done = std::sync::atomic::AtomicU64::new(0);
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let workers = workers.min(pending.len()).max(1);
    let step_style = ProgressStyle::with_template("{prefix:>18} {bar:30} {pos}/{len} steps {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    std::thread::scope(|scope| {
        for w in 0..workers {
            let bar = mp.add(ProgressBar::new(0));
            bar.set_style(step_style.clone());
            bar.set_prefix(format!("worker {w}"));
            let (next, finished, steps_done, failures, pending, overall, log) = (
                &next,
                &finished,
                &steps_done,
                &failures,
                &pending,
                &overall,
                &log,
            );
            scope.spawn(move || {
                loop {
                    if ctl.stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(p) = pending.get(i) else { break };
                    let name = p.job.name.as_str();
                    let total = p.job.cfg.steps();
                    bar.set_length(total);
                    bar.set_position(0);
                    bar.set_prefix(name.to_string());
                    let t0 = Instant::now();
                    let progress = |done: u64, total: u64| {
                        if done.is_multiple_of(20) || done == total {
                            bar.set_position(done);
                        }
                        steps_done.fetch_add(1, Ordering::Relaxed);
                        if let Some(f) = ctl.on_step {
                            f(name, done, total);
                        }
                    };
                    let opts = SimOptions {
                        out: Some(p.dir.clone()),
                        dump: None,
                        progress: Some(&progress),
                        stop: Some(ctl.stop),
                    };
                    if let Some(parent) = p.dir.parent() {
                        if let Err(e) = std::fs::create_dir_all(parent) {
                            failures
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(format!("{name}: cannot create {}: {e}", parent.display()));
                            continue;
                        }
                    }
                    let result = if p.job.processes {
                        run_in_processes(&p.job.cfg, &p.dir).map_err(RunFailure::Other)
                    } else {
                        swarm_sim::run(&p.job.cfg, &opts).map_err(|e| match e {
                            SimError::Interrupted { .. } => RunFailure::Interrupted,
                            other => RunFailure::Other(other.to_string()),
                        })
                    };
                    match result {
                        Ok(s) => {
                            let k = finished.fetch_add(1, Ordering::SeqCst) + 1;
                            overall.inc(1);
                            let el = started.elapsed().as_secs_f64();
                            let frac = steps_done.load(Ordering::Relaxed) as f64
                                / total_steps.max(1) as f64;
                            let eta = if frac > 0.0 { el / frac - el } else { 0.0 };
                            log(format!(
                                "[{k}/{}] {name} done in {:.1} s: mu_a {:.3}, mu_p {:.4}, solve mean {:.2e} s; elapsed {}, ETA {}",
                                pending.len(),
                                t0.elapsed().as_secs_f64(),
                                s.mu_a,
                                s.mu_p,
                                s.solve_time_mean_s,
                                fmt_dur(el),
                                fmt_dur(eta)
                            ));
                        }
                        Err(RunFailure::Interrupted) => break,
                        Err(RunFailure::Other(e)) => {
                            log(format!("{name} FAILED: {e}"));
                            failures
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(format!("{name}: {e}"));
                        }
                    }
                }
                bar.finish_and_clear();
            });
        }
    });
    overall.finish_and_clear();
    let ran = finished.load(Ordering::SeqCst);
    let wall_s = started.elapsed().as_secs_f64();
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    if !failures.is_empty() {
        return Err(ExperimentError::Failed(format!(
            "{} run(s) failed: {}",
            failures.len(),
            failures.join("; ")
        )));
    }
    if skipped + ran < planned.len() {
        return Err(ExperimentError::Failed(format!(
            "interrupted: {} of {} runs finished ({} in this invocation); \
             finished runs are kept, re-run the same command to resume",
            skipped + ran,
            planned.len(),
            ran
        )));
    }
    Ok(ExecStats {
        ran,
        skipped,
        wall_s,
    })
}

/// Read the summaries of finished runs (all jobs must be done).
pub fn summaries(planned: &[Planned]) -> Result<Vec<Summary>, ExperimentError> {
    planned
        .iter()
        .map(|p| {
            let path = p.dir.join("summary.json");
            read_summary(&path)
                .map_err(|e| ExperimentError::Failed(format!("{}: {e}", path.display())))
        })
        .collect()
}

/// A study's batch from start to the tables' input: [`execute`] the runs
/// not done yet, then read every run's summary, in plan order.
pub fn execute_and_read(
    planned: &[Planned],
    workers: usize,
    ctl: &Control,
) -> Result<(ExecStats, Vec<Summary>), ExperimentError> {
    let stats = execute(planned, workers, ctl)?;
    Ok((stats, summaries(planned)?))
}
