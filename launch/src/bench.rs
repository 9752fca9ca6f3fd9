//! `swarm bench`: speed of the multi-process system, as ratios against the
//! single-process simulator measured in the same invocation (SPEC: speed is
//! reported, never asserted).
//!
//! * `swarm bench lockstep --sizes 10,20,50,150 --duration S [--repeats K]`:
//!   wall time and CPU time (every process, user + system) per step of
//!   `swarm run` (lockstep) and of `swarm sim`, same configuration; prints a
//!   Markdown table with the ratios. With K > 1 it alternates K sim/run
//!   pairs per size and reports the median pair (by wall ratio) and the
//!   range of the wall ratio: the shared machine's speed drifts within
//!   seconds, and a pair run back to back is the fairest comparison.
//! * `swarm bench realtime --sizes 50,100,150 --duration 60`: realtime runs;
//!   prints deadline misses and faults per n (the capacity is the largest n
//!   with zero misses).
//! * `--transport zenoh` (with `--zenoh-mode peer|client`): realtime runs go
//!   over Zenoh; lockstep runs a `swarm sim` / iceoryx2 / Zenoh triple per
//!   repeat and reports the Zenoh/iceoryx2 wall-time ratio (the median
//!   triple by that ratio, and its range).

use crate::common::{CliError, RunFlags};
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::Command;

/// Flags of `swarm bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub which: BenchKind,
}

/// Which benchmark.
#[derive(Subcommand, Debug)]
pub enum BenchKind {
    /// Lockstep multi-process vs single-process wall time per step.
    Lockstep(BenchFlags),
    /// Realtime runs at T: deadline misses per swarm size.
    Realtime(BenchFlags),
    /// A long realtime run: RSS of every process at the start and the end, misses, faults.
    Soak(SoakFlags),
}

/// Flags of `swarm bench soak`.
#[derive(Args, Debug)]
pub struct SoakFlags {
    /// Swarm size.
    #[arg(long, short = 'n', default_value_t = 50)]
    pub agents: usize,
    /// Wall time (s) of the realtime run.
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// Run directory (kept).
    #[arg(long, default_value = "runs/soak")]
    pub out: PathBuf,
}

fn status_kib(pid: u32, key: &str) -> Option<u64> {
    let t = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    t.lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn soak(f: &SoakFlags) -> Result<(), CliError> {
    if f.agents < 2 || f.duration < 20.0 {
        return Err(CliError::Invalid(format!(
            "invalid soak: need --agents >= 2 and --duration >= 20 (got {} and {})",
            f.agents, f.duration
        )));
    }
    // No clearing of `--out` first: the run replaces a previous run's
    // directory there and refuses anything else (a user's directory given
    // by mistake must survive).
    let mut child = Command::new(swarm_exe()?)
        .args([
            "run",
            "--clock",
            "realtime",
            "--no-plots",
            "--quiet",
            "-n",
            &f.agents.to_string(),
            "--duration",
            &f.duration.to_string(),
            "--out",
        ])
        .arg(&f.out)
        .spawn()
        .map_err(|e| CliError::Failed(format!("cannot start swarm run: {e}")))?;
    let sample = |pids: &[u32]| -> Vec<(u32, u64, u64)> {
        pids.iter()
            .map(|&p| {
                (
                    p,
                    status_kib(p, "VmRSS:").unwrap_or(0),
                    status_kib(p, "VmHWM:").unwrap_or(0),
                )
            })
            .collect()
    };
    std::thread::sleep(std::time::Duration::from_secs(10));
    let pids = swarm_sched::children_of(child.id());
    let first = sample(&pids);
    std::thread::sleep(std::time::Duration::from_secs_f64(
        (f.duration - 15.0).max(1.0),
    ));
    let last = sample(&pids);
    let st = child.wait().map_err(|e| CliError::Failed(e.to_string()))?;
    if !st.success() {
        return Err(CliError::Failed(format!("the soak run failed ({st})")));
    }
    let s = swarm_output::read_summary(&f.out.join("summary.json"))
        .map_err(|e| CliError::Failed(e.to_string()))?;
    println!(
        "command: swarm bench soak -n {} --duration {}",
        f.agents, f.duration
    );
    println!(
        "steps {}, deadline misses {}, faults {}, collisions {}",
        s.steps,
        s.deadline_misses,
        s.faults.len(),
        s.collisions
    );
    println!("| process | RSS at 10 s (KiB) | RSS at end (KiB) | peak RSS (KiB) |");
    println!("|---|---|---|---|");
    let mut agent_growth = Vec::new();
    for (k, (a, b)) in first.iter().zip(&last).enumerate() {
        let label = if k == 0 {
            "coordinator".to_string()
        } else {
            format!("agent process {k}")
        };
        if k == 0 || k <= 3 {
            println!("| {label} | {} | {} | {} |", a.1, b.1, b.2);
        }
        if k > 0 {
            agent_growth.push(b.1 as i64 - a.1 as i64);
        }
    }
    if let (Some(min), Some(max)) = (agent_growth.iter().min(), agent_growth.iter().max()) {
        println!(
            "agents: RSS change from 10 s to the end between {min} and {max} KiB over {} agents",
            agent_growth.len()
        );
    }
    Ok(())
}

/// Flags shared by the benchmarks.
#[derive(Args, Debug)]
pub struct BenchFlags {
    /// Swarm sizes, comma separated.
    #[arg(long, default_value = "10,20,50,150")]
    pub sizes: String,
    #[command(flatten)]
    pub run: RunFlags,
    /// Scratch directory for the runs (removed afterwards).
    #[arg(long, default_value = "runs/bench")]
    pub out: PathBuf,
    /// Lockstep: alternating sim/run pairs per size (the table shows the
    /// median pair); realtime: runs per size (one row each).
    #[arg(long, default_value_t = 1)]
    pub repeats: usize,
    /// Keep every run's directory under `--out` (its `misses.csv`,
    /// `metrics.csv`, `summary.json`: what a miss report reads), numbered
    /// in the order the bench ran them (`run-iceoryx2-n50-1`, ...); without
    /// it each run's directory is removed once its summary is read.
    #[arg(long)]
    pub keep: bool,
    /// The agents' scheduling policy of the runs (`swarm run
    /// --agent-scheduling`; default: its default, batch).
    #[arg(long, value_enum)]
    pub agent_scheduling: Option<swarm_agent::Scheduling>,
    /// The transport of the runs: iceoryx2, or zenoh (lockstep: measured
    /// against iceoryx2 in the same invocation).
    #[arg(long, default_value_t = swarm_ipc::TransportKind::Iceoryx2)]
    pub transport: swarm_ipc::TransportKind,
    /// The agents' Zenoh mode (with --transport zenoh; default: client).
    #[arg(long = "zenoh-mode")]
    pub zenoh_mode: Option<swarm_ipc::ZenohMode>,
}

impl BenchFlags {
    /// The `swarm run` flags of the chosen transport.
    fn transport_args(&self) -> Vec<String> {
        let mut a = vec!["--transport".to_string(), self.transport.to_string()];
        if let Some(m) = self.zenoh_mode {
            a.push("--zenoh-mode".into());
            a.push(m.to_string());
        }
        a
    }

    fn check(&self) -> Result<(), CliError> {
        if self.zenoh_mode.is_some() && self.transport != swarm_ipc::TransportKind::Zenoh {
            return Err(CliError::Invalid(
                "invalid --zenoh-mode: it needs --transport zenoh".into(),
            ));
        }
        Ok(())
    }
}

/// CPU time (user + system) of every waited-for descendant so far.
fn children_cpu_s() -> f64 {
    // SAFETY: getrusage fills the struct we pass.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(u.ru_utime) + tv(u.ru_stime)
}

/// The `--agent-scheduling` and transport part of the printed command line.
fn scheduling_flag(f: &BenchFlags) -> String {
    let mut s = f
        .agent_scheduling
        .map(|s| format!(" --agent-scheduling {}", s.as_str()))
        .unwrap_or_default();
    if f.transport != swarm_ipc::TransportKind::Iceoryx2 {
        s.push_str(&format!(" --transport {}", f.transport));
    }
    if let Some(m) = f.zenoh_mode {
        s.push_str(&format!(" --zenoh-mode {m}"));
    }
    s
}

/// One sim/run pair of the lockstep bench.
struct Pair {
    sim: swarm_output::Summary,
    run: swarm_output::Summary,
    sim_cpu_s: f64,
    run_cpu_s: f64,
}

impl Pair {
    fn wall_ratio(&self) -> f64 {
        self.run.wall_time_per_step_s / self.sim.wall_time_per_step_s
    }
}

fn sizes(s: &str) -> Result<Vec<usize>, CliError> {
    s.split(',')
        .map(|x| {
            x.trim().parse::<usize>().map_err(|_| {
                CliError::Invalid(format!(
                    "invalid --sizes entry {x:?}: expected a whole number"
                ))
            })
        })
        .collect()
}

fn swarm_exe() -> Result<PathBuf, CliError> {
    std::env::current_exe()
        .map_err(|e| CliError::Failed(format!("cannot find the swarm executable: {e}")))
}

fn one(
    kind: &str,
    n: usize,
    flags: &BenchFlags,
    extra: &[String],
) -> Result<swarm_output::Summary, CliError> {
    let mut cfg = flags.run.resolve()?;
    cfg.agents = n;
    cfg.validate()?;
    let label = extra
        .iter()
        .position(|a| a == "--transport")
        .and_then(|i| extra.get(i + 1))
        .map(|t| format!("-{t}"))
        .unwrap_or_default();
    // Not cleared first: the run replaces a previous run there and refuses
    // anything else; the finished run is removed below.
    let dir = if flags.keep {
        static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let k = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        flags.out.join(format!("{kind}{label}-n{n}-{k}"))
    } else {
        flags.out.join(format!("{kind}{label}-n{n}"))
    };
    let mut cmd = Command::new(swarm_exe()?);
    cmd.arg(kind)
        .arg("--no-plots")
        .arg("--quiet")
        .arg("--out")
        .arg(&dir);
    cmd.arg("-n")
        .arg(n.to_string())
        .arg("--seed")
        .arg(cfg.seed.to_string())
        .arg("--duration")
        .arg(cfg.duration_s.to_string());
    cmd.arg("--strategy")
        .arg(cfg.strategy.as_str())
        .arg("--policy")
        .arg(cfg.policy.as_str());
    if let Some(c) = &flags.run.config {
        cmd.arg("--config").arg(c);
    }
    for s in &flags.run.set {
        cmd.arg("--set").arg(s);
    }
    cmd.args(extra);
    if kind == "run" {
        if let Some(s) = flags.agent_scheduling {
            cmd.arg("--agent-scheduling").arg(s.as_str());
        }
    }
    // The run's processes are the launcher's children: their CPU time
    // reaches us when the launcher has waited for them and we for it.
    let st = cmd
        .status()
        .map_err(|e| CliError::Failed(format!("cannot run swarm {kind}: {e}")))?;
    if !st.success() {
        return Err(CliError::Failed(format!(
            "swarm {kind} -n {n} failed ({st})"
        )));
    }
    let s = swarm_output::read_summary(&dir.join("summary.json"))
        .map_err(|e| CliError::Failed(e.to_string()))?;
    if !flags.keep {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(s)
}

/// The realtime period T of the bench's configuration (s).
fn period_s(f: &BenchFlags) -> Result<f64, CliError> {
    Ok(f.run.resolve()?.dt)
}

/// A period in ms, without trailing zeros.
fn g_ms(s: f64) -> String {
    let v = format!("{:.3}", s * 1e3);
    v.trim_end_matches('0').trim_end_matches('.').to_string()
}

fn strings(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// One sim / iceoryx2 / Zenoh triple of the lockstep bench.
struct Triple {
    sim: swarm_output::Summary,
    iox: swarm_output::Summary,
    zenoh: swarm_output::Summary,
    iox_cpu_s: f64,
    zenoh_cpu_s: f64,
}

impl Triple {
    fn ratio(&self) -> f64 {
        self.zenoh.wall_time_per_step_s / self.iox.wall_time_per_step_s
    }
}

/// `swarm bench lockstep --transport zenoh`: per n, `--repeats` triples
/// run back to back; the median triple by the Zenoh/iceoryx2 wall ratio.
fn lockstep_transports(f: &BenchFlags, cpu: &str, cores: usize) -> Result<(), CliError> {
    let ns = sizes(&f.sizes)?;
    if f.repeats == 0 {
        return Err(CliError::Invalid(
            "invalid --repeats 0: need at least one triple".into(),
        ));
    }
    println!(
        "machine: {cpu}, {cores} cores; command: swarm bench lockstep --sizes {} --repeats {}{}",
        f.sizes,
        f.repeats,
        scheduling_flag(f)
    );
    println!("| n | steps | swarm sim us/step | iceoryx2 us/step | Zenoh us/step | Zenoh/iceoryx2 wall (range) | Zenoh/sim wall | CPU us/step iceoryx2 / Zenoh |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut zenoh_args = strings(&["--clock", "lockstep"]);
    zenoh_args.extend(f.transport_args());
    for n in ns {
        let mut triples = Vec::with_capacity(f.repeats);
        for _ in 0..f.repeats {
            let sim = one("sim", n, f, &[])?;
            let c0 = children_cpu_s();
            let iox = one(
                "run",
                n,
                f,
                &strings(&["--clock", "lockstep", "--transport", "iceoryx2"]),
            )?;
            let c1 = children_cpu_s();
            let zenoh = one("run", n, f, &zenoh_args)?;
            let c2 = children_cpu_s();
            triples.push(Triple {
                sim,
                iox,
                zenoh,
                iox_cpu_s: c1 - c0,
                zenoh_cpu_s: c2 - c1,
            });
        }
        triples.sort_by(|a, b| a.ratio().total_cmp(&b.ratio()));
        let (lo, hi) = (triples[0].ratio(), triples[triples.len() - 1].ratio());
        let t = &triples[triples.len() / 2];
        let steps = t.sim.steps.max(1) as f64;
        println!(
            "| {n} | {} | {:.1} | {:.1} | {:.1} | {:.2} ({lo:.2}-{hi:.2}) | {:.2} | {:.1} / {:.1} |",
            t.sim.steps,
            t.sim.wall_time_per_step_s * 1e6,
            t.iox.wall_time_per_step_s * 1e6,
            t.zenoh.wall_time_per_step_s * 1e6,
            t.ratio(),
            t.zenoh.wall_time_per_step_s / t.sim.wall_time_per_step_s,
            t.iox_cpu_s / steps * 1e6,
            t.zenoh_cpu_s / steps * 1e6,
        );
    }
    Ok(())
}

/// Run `swarm bench`.
pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    match &args.which {
        BenchKind::Soak(f) => {
            println!("machine: {cpu}, {cores} cores");
            soak(f)?;
        }
        BenchKind::Lockstep(f) if f.transport == swarm_ipc::TransportKind::Zenoh => {
            f.check()?;
            if let Some(s) = f.agent_scheduling {
                crate::run::check_scheduling(s)?;
            }
            lockstep_transports(f, &cpu, cores)?;
        }
        BenchKind::Lockstep(f) => {
            f.check()?;
            if let Some(s) = f.agent_scheduling {
                crate::run::check_scheduling(s)?;
            }
            let ns = sizes(&f.sizes)?;
            if f.repeats == 0 {
                return Err(CliError::Invalid(
                    "invalid --repeats 0: need at least one sim/run pair".into(),
                ));
            }
            println!(
                "machine: {cpu}, {cores} cores; command: swarm bench lockstep --sizes {} --repeats {}{}",
                f.sizes,
                f.repeats,
                scheduling_flag(f)
            );
            println!("| n | steps | swarm sim us/step | swarm run us/step | ratio run/sim (range) | CPU us/step sim / run | CPU ratio | mean solve us (run) |");
            println!("|---|---|---|---|---|---|---|---|");
            for n in ns {
                let mut pairs = Vec::with_capacity(f.repeats);
                for _ in 0..f.repeats {
                    let c0 = children_cpu_s();
                    let sim = one("sim", n, f, &[])?;
                    let c1 = children_cpu_s();
                    let run = one("run", n, f, &strings(&["--clock", "lockstep"]))?;
                    let c2 = children_cpu_s();
                    pairs.push(Pair {
                        sim,
                        run,
                        sim_cpu_s: c1 - c0,
                        run_cpu_s: c2 - c1,
                    });
                }
                pairs.sort_by(|a, b| a.wall_ratio().total_cmp(&b.wall_ratio()));
                let (lo, hi) = (pairs[0].wall_ratio(), pairs[pairs.len() - 1].wall_ratio());
                let p = &pairs[pairs.len() / 2];
                let steps = p.sim.steps.max(1) as f64;
                let (sim_cpu, run_cpu) = (p.sim_cpu_s / steps * 1e6, p.run_cpu_s / steps * 1e6);
                println!(
                    "| {n} | {} | {:.1} | {:.1} | {:.2} ({lo:.2}-{hi:.2}) | {sim_cpu:.1} / {run_cpu:.1} | {:.2} | {:.2} |",
                    p.sim.steps,
                    p.sim.wall_time_per_step_s * 1e6,
                    p.run.wall_time_per_step_s * 1e6,
                    p.wall_ratio(),
                    run_cpu / sim_cpu.max(1e-9),
                    p.run.solve_time_mean_s * 1e6
                );
            }
        }
        BenchKind::Realtime(f) => {
            f.check()?;
            if let Some(s) = f.agent_scheduling {
                crate::run::check_scheduling(s)?;
            }
            let ns = sizes(&f.sizes)?;
            println!(
                "machine: {cpu}, {cores} cores; command: swarm bench realtime --sizes {} --repeats {}{}",
                f.sizes,
                f.repeats,
                scheduling_flag(f)
            );
            println!(
                "| n | steps | deadline misses | faults | critical path p99 / max (ms; T = {} ms) | mean solve us | p99 solve us |",
                g_ms(period_s(f)?)
            );
            println!("|---|---|---|---|---|---|---|");
            let mut ranges = Vec::new();
            for n in ns {
                let mut misses = Vec::new();
                for _ in 0..f.repeats.max(1) {
                    let mut extra = strings(&["--clock", "realtime"]);
                    extra.extend(f.transport_args());
                    let r = one("run", n, f, &extra)?;
                    let ms = |x: Option<f64>| x.map_or("-".into(), |v| format!("{:.2}", v * 1e3));
                    println!(
                        "| {n} | {} | {} | {} | {} / {} | {:.1} | {:.1} |",
                        r.steps,
                        r.deadline_misses,
                        r.faults.len(),
                        ms(r.critical_path_p99_s),
                        ms(r.critical_path_max_s),
                        r.solve_time_mean_s * 1e6,
                        r.solve_time_p99_s * 1e6
                    );
                    misses.push((r.deadline_misses, r.faults.len()));
                }
                ranges.push((n, misses));
            }
            for (n, m) in ranges {
                let lo = m.iter().map(|x| x.0).min().unwrap_or(0);
                let hi = m.iter().map(|x| x.0).max().unwrap_or(0);
                let faults: usize = m.iter().map(|x| x.1).sum();
                println!(
                    "n = {n}: deadline misses {lo}-{hi} over {} run(s), {faults} fault event(s) in all",
                    m.len()
                );
            }
        }
    }
    Ok(())
}
