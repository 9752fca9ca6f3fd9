//! Test support shared by the `ipc-echo` stub, the benchmark and the tests.

use crate::msg::*;

/// The plan the `ipc-echo` agent stub answers a broadcast with: everything
/// is a deterministic function of the broadcast and the agent index, so a
/// test can check every reply exactly.
pub fn echo_plan(state: &SwarmStateMsg, agent: usize) -> PlanMsg {
    let me = state.agents[agent];
    let horizon = (state.horizon as usize).min(MAX_HORIZON);
    let mut plan = PlanMsg::ZERO;
    plan.step = state.step;
    plan.agent = agent as u32;
    plan.horizon = horizon as u32;
    plan.status = PLAN_SOLVED;
    let seed = state.step as usize + agent * 7 + me.state[0].abs() as usize;
    for k in 0..horizon {
        plan.modes[k] = ((seed + 3 * k) % swarm_model::MODE_COUNT + 1) as u8;
        for d in 0..6 {
            plan.predicted[k][d] = me.state[d] + (k + 1) as f64;
        }
    }
    plan.state = me.state;
    plan.cost = me.state.iter().sum();
    plan
}

/// The agent entries a test coordinator broadcasts at `step`: agent `i`'s
/// state is `[step, i, step + i, 0.5, -0.5, i / 10]`, its last modes the
/// echo of the previous step.
pub fn test_agents(step: u64, n: usize) -> Vec<AgentStateMsg> {
    (0..n)
        .map(|i| {
            let s = step as f64;
            let f = i as f64;
            let mut last = [0u8; MAX_HORIZON];
            for (k, m) in last.iter_mut().enumerate() {
                *m = ((step as usize + k + i) % swarm_model::MODE_COUNT) as u8;
            }
            AgentStateMsg::new([s, f, s + f, 0.5, -0.5, f / 10.0], last, AGENT_ACTIVE)
        })
        .collect()
}

/// `plan` as a reader sees it once the process with id `pid` wrote it
/// (the ports stamp [`PlanMsg::pid`]).
pub fn stamped(plan: PlanMsg, pid: u32) -> PlanMsg {
    PlanMsg { pid, ..plan }
}

/// The path of example `name` of package `package`, in the target
/// directory and profile this test binary was built into
/// (`target/<profile>/examples/`). The test-only programs (the `ipc-echo`
/// stub, the `swarm-rogue` fault injector) are examples, so that nobody
/// installs them as commands; `cargo test` builds the examples, but
/// `cargo test --test X` does not, so the first call in a test process
/// runs `cargo build --example` with the test's own cargo, target
/// directory and profile (a no-op when the example is up to date).
/// Panics, as test support, when that fails.
pub fn example_binary(package: &str, name: &str) -> std::path::PathBuf {
    use std::sync::{Mutex, OnceLock};
    static BUILT: OnceLock<Mutex<Vec<String>>> = OnceLock::new();
    let exe = std::env::current_exe().expect("the test binary's path");
    // target/<profile>/deps/<test>-<hash>
    let profile_dir = exe
        .parent()
        .and_then(std::path::Path::parent)
        .expect("a test binary in target/<profile>/deps");
    let target_dir = profile_dir.parent().expect("target/<profile>");
    let profile = profile_dir
        .file_name()
        .and_then(|p| p.to_str())
        .expect("a profile directory name");
    let path = profile_dir.join("examples").join(name);
    let mut built = BUILT
        .get_or_init(|| Mutex::new(Vec::new()))
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if !built.iter().any(|b| b == name) {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let profile_flag = match profile {
            "debug" => "--profile=dev".to_string(),
            p => format!("--profile={p}"),
        };
        let status = std::process::Command::new(cargo)
            .args(["build", "--quiet", "-p", package, "--example", name])
            .arg(profile_flag)
            .arg("--target-dir")
            .arg(target_dir)
            .status()
            .expect("run cargo build --example");
        assert!(
            status.success(),
            "cargo build -p {package} --example {name} failed"
        );
        built.push(name.to_string());
    }
    assert!(path.exists(), "{} was not built", path.display());
    path
}
