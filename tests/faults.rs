//! Reliability end to end: an agent SIGKILLed mid-run (lockstep and
//! realtime), a restarted agent rejoining, every agent stalled at once in
//! realtime, a SIGKILLed coordinator, and a rogue process in a live run's
//! namespace.

mod common;
use common::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn run_id(tag: &str) -> String {
    format!("f{}-{tag}", std::process::id())
}

fn cmdline(pid: u32) -> String {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|b| String::from_utf8_lossy(&b).replace('\0', " "))
        .unwrap_or_default()
}

/// Start `swarm run` and wait until its n agents and coordinator are up and stepping.
// The child is returned to the caller, which waits on it (the lint cannot see that).
#[allow(clippy::zombie_processes)]
fn start(args: &[&str], out: &std::path::Path, n: usize) -> (Child, Vec<u32>) {
    let mut child = Command::new(swarm_bin())
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start swarm run");
    let t = Instant::now();
    let partial = out.with_file_name(format!(
        "{}.partial",
        out.file_name().unwrap().to_string_lossy()
    ));
    loop {
        let kids = children_of(child.id());
        if kids.len() == n + 1 && partial.join("metrics.csv").is_file() {
            std::thread::sleep(Duration::from_millis(300));
            return (child, kids);
        }
        if t.elapsed() > Duration::from_secs(30) {
            // Kill only what this test started (the launcher takes its children down).
            let _ = child.kill();
            let _ = child.wait();
            panic!("run did not start: {kids:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// [`start`] a 3 s realtime run of 4 agents with `extra` arguments.
fn start_realtime_4(id: &str, extra: &[&str], out: &std::path::Path) -> (Child, Vec<u32>) {
    let mut args = vec![
        "run",
        "--run-id",
        id,
        "-n",
        "4",
        "--duration",
        "3",
        "--clock",
        "realtime",
        "--no-plots",
        "--quiet",
    ];
    args.extend_from_slice(extra);
    start(&args, out, 4)
}

fn find(kids: &[u32], needle: &str) -> u32 {
    *kids
        .iter()
        .find(|&&k| cmdline(k).contains(needle))
        .unwrap_or_else(|| panic!("no child matching {needle}"))
}

fn kill9(pid: u32) {
    // SAFETY: SIGKILL to a process this test started (a child of its launcher).
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
}

fn check_complete_after_fault(out: &std::path::Path, n: usize, agent: usize) -> serde_json::Value {
    let s = summary(out);
    let faults = s["faults"].as_array().expect("faults list");
    let f = faults
        .iter()
        .find(|f| f["agent"].as_u64() == Some(agent as u64))
        .unwrap_or_else(|| panic!("no fault for agent {agent}: {s}"));
    assert!(f["cause"].as_str().is_some() && f["step"].as_u64().is_some());
    assert_eq!(
        s["collisions"].as_u64(),
        Some(0),
        "collisions after the fault"
    );
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert_eq!(traj.states.len(), (steps + 1) * n, "trajectory incomplete");
    assert_eq!(traj.modes.len(), steps * n);
    // After the fault the dead UAV holds still.
    let k = f["step"].as_u64().unwrap() as usize;
    for step in (k + 1)..steps {
        assert_eq!(
            traj.modes[step * n + agent],
            1,
            "failed agent moved at step {step}"
        );
    }
    s
}

#[test]
fn sigkill_of_an_agent_in_lockstep_run_completes() {
    let base = scratch("kill-lockstep");
    let out = base.join("r");
    let id = run_id("kl");
    let (mut child, kids) = start(
        &[
            "run",
            "--run-id",
            &id,
            "-n",
            "6",
            "--seed",
            "2",
            "--duration",
            "100",
            "--no-plots",
            "--quiet",
        ],
        &out,
        6,
    );
    kill9(find(&kids, "--agent 2 "));
    let st = child.wait().expect("launcher");
    assert!(st.success(), "run did not complete: {st:?}");
    let s = check_complete_after_fault(&out, 6, 2);
    assert_eq!(s["steps"].as_u64(), Some(10_000));
}

#[test]
fn sigkill_of_an_agent_in_realtime_run_completes() {
    let base = scratch("kill-realtime");
    let out = base.join("r");
    let id = run_id("kr");
    let (mut child, kids) = start(
        &[
            "run",
            "--run-id",
            &id,
            "-n",
            "6",
            "--seed",
            "3",
            "--duration",
            "4",
            "--clock",
            "realtime",
            "--no-plots",
            "--quiet",
        ],
        &out,
        6,
    );
    kill9(find(&kids, "--agent 4 "));
    let st = child.wait().expect("launcher");
    assert!(st.success(), "run did not complete: {st:?}");
    let s = check_complete_after_fault(&out, 6, 4);
    assert_eq!(s["steps"].as_u64(), Some(400));
}

#[test]
fn restarted_agent_rejoins_and_plans_again() {
    let base = scratch("restart");
    let out = base.join("r");
    let id = run_id("rs");
    let (mut child, kids) = start(
        &[
            "run",
            "--run-id",
            &id,
            "-n",
            "5",
            "--seed",
            "4",
            "--duration",
            "6",
            "--clock",
            "realtime",
            "--restart-failed",
            "--no-plots",
            "--quiet",
        ],
        &out,
        5,
    );
    kill9(find(&kids, "--agent 1 "));
    let st = child.wait().expect("launcher");
    assert!(st.success(), "{st:?}");
    let s = summary(&out);
    let faults = s["faults"].as_array().expect("faults");
    assert!(
        faults.iter().any(|f| f["agent"] == 1),
        "agent 1's death or restart is not in the faults: {faults:?}"
    );
    // It plans again before the run ends: its solves are recorded in the last steps.
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    let steps = s["steps"].as_u64().unwrap() as usize;
    let planned_late = ((steps - 50)..steps)
        .filter(|k| traj.solve_times[k * 5 + 1].is_finite())
        .count();
    assert!(
        planned_late > 25,
        "the restarted agent did not plan again ({planned_late} of the last 50 steps)"
    );
}

#[test]
fn sigkill_of_the_coordinator_leaves_no_agent_behind() {
    let base = scratch("kill-coord");
    let out = base.join("r");
    let id = run_id("kc");
    let (mut child, kids) = start(
        &[
            "run",
            "--run-id",
            &id,
            "-n",
            "5",
            "--duration",
            "600",
            "--clock",
            "realtime",
            "--no-plots",
            "--quiet",
        ],
        &out,
        5,
    );
    let coord = find(&kids, "swarm-coordinator");
    kill9(coord);
    let t = Instant::now();
    let agents: Vec<u32> = kids.iter().copied().filter(|&k| k != coord).collect();
    while agents.iter().any(|&a| alive(a)) && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "agents outlived the coordinator by {:?}",
        t.elapsed()
    );
    let st = child.wait().expect("launcher");
    assert_eq!(
        st.code(),
        Some(1),
        "the launcher must report the failure: {st:?}"
    );
    let mut err = String::new();
    use std::io::Read;
    let _ = child.stderr.take().map(|mut e| e.read_to_string(&mut err));
    assert!(err.contains("coordinator failed"), "{err}");
    // The next run starts cleanly.
    let again = base.join("again");
    let a = again.to_string_lossy().into_owned();
    let id2 = run_id("kc2");
    swarm_ok(&[
        "run",
        "--run-id",
        &id2,
        "-n",
        "5",
        "--duration",
        "1",
        "--out",
        &a,
        "--no-plots",
        "--quiet",
    ]);
}

#[test]
fn a_rogue_process_changes_nothing() {
    let base = scratch("rogue");
    let out = base.join("r");
    let id = run_id("rg");
    // A realtime run, so the rogue acts while the swarm is flying.
    let (mut child, _) = start_realtime_4(&id, &["--seed", "6"], &out);
    let rogue = Command::new(env!("CARGO_BIN_EXE_swarm-rogue"))
        .args(["--run-id", &id, "--agents", "4", "--seconds", "1"])
        .output()
        .expect("run the rogue");
    assert!(
        rogue.status.success(),
        "{}",
        String::from_utf8_lossy(&rogue.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&rogue.stdout).expect("rogue report");
    // Every publisher and plan writer slot was refused (one per service); only the wake board opens.
    assert_eq!(report["refused"].as_u64(), Some(5), "{report}");
    assert_eq!(report["samples_sent"].as_u64(), Some(0), "{report}");
    assert!(
        report["wakeups_sent"].as_u64().unwrap_or(0) > 100,
        "{report}"
    );
    assert!(child.wait().expect("launcher").success());
    let s = summary(&out);
    assert_eq!(s["collisions"].as_u64(), Some(0));
    // No process died or was cut off. On a loaded 2-core machine (the other
    // tests of this file run in parallel) a realtime agent may miss three
    // deadlines in a row and rejoin: that is the clock's doing, not the
    // rogue's, and shows up as deadline misses.
    let faults = s["faults"].as_array().cloned().unwrap_or_default();
    let misses = s["deadline_misses"].as_u64().unwrap_or(0);
    for f in &faults {
        let cause = f["cause"].as_str().unwrap_or("");
        assert!(
            misses > 0 && (cause.contains("deadline misses") || cause.starts_with("rejoined")),
            "unexpected fault {f} in {s}"
        );
    }
    // Same trajectory as the simulator: the spurious wake-ups changed nothing (when no
    // deadline was missed, which a loaded machine may cause).
    if s["deadline_misses"].as_u64() == Some(0) {
        let sim = base.join("sim");
        let ss = sim.to_string_lossy().into_owned();
        swarm_ok(&[
            "sim",
            "-n",
            "4",
            "--seed",
            "6",
            "--duration",
            "3",
            "--out",
            &ss,
            "--no-plots",
            "--quiet",
        ]);
        let tr = swarm_output::Trajectory::read(&out.join("trajectory.bin")).unwrap();
        let ts = swarm_output::Trajectory::read(&sim.join("trajectory.bin")).unwrap();
        assert!(
            tr.states == ts.states && tr.modes == ts.modes,
            "the rogue changed the trajectory"
        );
    }
}

#[test]
fn every_agent_stalled_at_once_fails_and_rejoins_in_realtime() {
    // SIGSTOP every agent for longer than three periods: each misses three
    // deadlines in a row and is declared failed, so for a while no agent is
    // active at all. After SIGCONT they plan again and must rejoin — which
    // needs the coordinator to keep draining plans with every agent failed.
    let base = scratch("stall-all");
    let out = base.join("r");
    let id = run_id("sa");
    let n = 4;
    let (child, kids) = start_realtime_4(&id, &[], &out);
    let agents: Vec<u32> = kids
        .iter()
        .copied()
        .filter(|&k| cmdline(k).contains("swarm-agent"))
        .collect();
    assert_eq!(agents.len(), n, "{kids:?}");
    for &a in &agents {
        // SAFETY: SIGSTOP to an agent this test's launcher started.
        unsafe { libc::kill(a as i32, libc::SIGSTOP) };
    }
    std::thread::sleep(Duration::from_millis(200));
    for &a in &agents {
        // SAFETY: as above, SIGCONT.
        unsafe { libc::kill(a as i32, libc::SIGCONT) };
    }
    let out_status = child.wait_with_output().expect("launcher");
    assert!(out_status.status.success(), "{out_status:?}");
    let s = summary(&out);
    assert_eq!(s["collisions"].as_u64(), Some(0), "{s}");
    let faults = s["faults"].as_array().cloned().unwrap_or_default();
    for i in 0..n as u64 {
        let of_i: Vec<&str> = faults
            .iter()
            .filter(|f| f["agent"].as_u64() == Some(i))
            .filter_map(|f| f["cause"].as_str())
            .collect();
        let failed_at = of_i
            .iter()
            .position(|c| c.contains("consecutive deadline misses"))
            .unwrap_or_else(|| panic!("agent {i} was not declared failed: {s}"));
        assert!(
            of_i[failed_at..].contains(&"rejoined: planning again"),
            "agent {i} did not rejoin: {s}"
        );
    }
}
