//! Per-step cost of the swarm's two communication patterns, with one OS
//! process per agent (the binary re-executes itself as the agents):
//!
//! * `chain`: the coordinator wakes all; agent i waits for agent i+1's plan
//!   (a full dependency chain n-1 → … → 0), publishes, wakes i-1 and the
//!   coordinator; the coordinator collects all n plans.
//! * `parallel`: the coordinator wakes all; every agent replies at once.
//!
//! Usage: `cargo run --release -p swarm-ipc --example ipc-chain-bench -- [--agents 10,50] [--steps 2000] [--warmup 100]`
//! Prints median / p99 / max step time per (n, pattern).

use std::process::{Child, Command as Proc, ExitCode, Stdio};
use std::time::{Duration, Instant};

use swarm_ipc::testing::{echo_plan, test_agents};
use swarm_ipc::*;

const T: Duration = Duration::from_secs(20);

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|p| args.get(p + 1).cloned())
}

fn agent_main(args: &[String]) -> Result<(), String> {
    let ns =
        RunNamespace::new(&arg(args, "--run-id").ok_or("--run-id")?).map_err(|e| e.to_string())?;
    let i: usize = arg(args, "--agent")
        .ok_or("--agent")?
        .parse()
        .map_err(|_| "--agent")?;
    let n: usize = arg(args, "--agents")
        .ok_or("--agents")?
        .parse()
        .map_err(|_| "--agents")?;
    let chain = arg(args, "--pattern").as_deref() == Some("chain");
    raise_fd_limit().map_err(|e| e.to_string())?;
    let mut ports = AgentPorts::open_timeout(&ns, i, n, T).map_err(|e| e.to_string())?;
    if chain && i + 1 < n {
        ports.open_plan_reader(i + 1).map_err(|e| e.to_string())?;
    }
    loop {
        let state = match ports.wait_state(T) {
            Ok(Some(s)) => s,
            Ok(None) => return Err("no state in time".into()),
            Err(e) if e.is_termination() => return Ok(()),
            Err(e) => return Err(e.to_string()),
        };
        if state.is_stop() {
            return Ok(());
        }
        if chain && i + 1 < n {
            loop {
                match ports.latest_plan(i + 1).map_err(|e| e.to_string())? {
                    Some(p) if p.step == state.step => break,
                    _ => {
                        if ports.wait_woken(T).map_err(|e| e.to_string())? == Wake::TimedOut {
                            return Err("upstream plan missing".into());
                        }
                    }
                }
            }
        }
        let plan = echo_plan(&state, i);
        drop(state);
        ports.publish_plan(&plan).map_err(|e| e.to_string())?;
        if chain && i > 0 {
            ports.wake_agents(&[i - 1]).map_err(|e| e.to_string())?;
        }
        ports.wake_coordinator().map_err(|e| e.to_string())?;
    }
}

struct Kids(Vec<Child>);
impl Drop for Kids {
    fn drop(&mut self) {
        for c in &mut self.0 {
            if c.try_wait().ok().flatten().is_none() {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

fn percentile(sorted: &[Duration], q: f64) -> Duration {
    let idx = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[idx]
}

fn run(n: usize, chain: bool, steps: usize, warmup: usize) -> Result<Vec<Duration>, String> {
    let pattern = if chain { "chain" } else { "parallel" };
    let ns = RunNamespace::unique(&format!("bench-{pattern}-{n}"));
    let mut coord = CoordinatorPorts::create(&ns, n).map_err(|e| e.to_string())?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut kids = Kids(Vec::new());
    for i in 0..n {
        kids.0.push(
            Proc::new(&exe)
                .args([
                    "--agent-mode",
                    "--run-id",
                    ns.run_id(),
                    "--agent",
                    &i.to_string(),
                ])
                .args(["--agents", &n.to_string(), "--pattern", pattern])
                .stdin(Stdio::null())
                .spawn()
                .map_err(|e| e.to_string())?,
        );
    }
    coord.wait_for_agents(T).map_err(|e| e.to_string())?;
    let mut times = Vec::with_capacity(steps);
    let mut plans = Vec::with_capacity(n * 2);
    for k in 0..(warmup + steps) as u64 {
        let agents = test_agents(k, n);
        let t0 = Instant::now();
        coord
            .publish_state(k, 8, Command::Plan, &agents)
            .map_err(|e| e.to_string())?;
        coord.wake_all().map_err(|e| e.to_string())?;
        plans.clear();
        while plans.len() < n {
            coord.drain_plans(&mut plans).map_err(|e| e.to_string())?;
            if plans.len() < n && coord.wait_woken(T).map_err(|e| e.to_string())? == Wake::TimedOut
            {
                return Err(format!("step {k}: {} of {n} plans", plans.len()));
            }
        }
        let dt = t0.elapsed();
        if plans.iter().any(|p| p.step != k) {
            return Err(format!("step {k}: stale plan"));
        }
        if k as usize >= warmup {
            times.push(dt);
        }
    }
    coord
        .publish_state(
            (warmup + steps) as u64,
            8,
            Command::Stop,
            &test_agents(0, n),
        )
        .map_err(|e| e.to_string())?;
    coord.wake_all().map_err(|e| e.to_string())?;
    for c in &mut kids.0 {
        let st = c.wait().map_err(|e| e.to_string())?;
        if !st.success() {
            return Err(format!("agent exited {st}"));
        }
    }
    drop(coord);
    let _ = ns.remove_files();
    Ok(times)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--agent-mode") {
        return match agent_main(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("bench agent: {e}");
                ExitCode::from(1)
            }
        };
    }
    if let Err(e) = raise_fd_limit() {
        eprintln!("cannot raise the fd limit: {e}");
    }
    let ns_list: Vec<usize> = arg(&args, "--agents")
        .unwrap_or_else(|| "10,50".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let steps: usize = arg(&args, "--steps")
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let warmup: usize = arg(&args, "--warmup")
        .and_then(|s| s.parse().ok())
        .unwrap_or(100);
    println!(
        "{:>4} {:>9} {:>7} {:>11} {:>11} {:>11} {:>11} {:>13}",
        "n", "pattern", "steps", "median", "p99", "max", "mean", "median/hop"
    );
    for &n in &ns_list {
        for chain in [true, false] {
            match run(n, chain, steps, warmup) {
                Ok(mut t) => {
                    t.sort();
                    let mean = t.iter().sum::<Duration>() / t.len() as u32;
                    let med = percentile(&t, 0.5);
                    let hop = if chain {
                        format!("{:?}", med / n as u32)
                    } else {
                        "-".into()
                    };
                    println!(
                        "{:>4} {:>9} {:>7} {:>11?} {:>11?} {:>11?} {:>11?} {:>13}",
                        n,
                        if chain { "chain" } else { "parallel" },
                        t.len(),
                        med,
                        percentile(&t, 0.99),
                        t[t.len() - 1],
                        mean,
                        hop
                    );
                }
                Err(e) => {
                    eprintln!("n={n} chain={chain}: {e}");
                    return ExitCode::from(1);
                }
            }
        }
    }
    ExitCode::SUCCESS
}
