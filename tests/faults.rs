//! Reliability end to end: an agent SIGKILLed mid-run (lockstep and
//! realtime), a restarted agent rejoining, every agent stalled at once in
//! realtime, a SIGKILLed coordinator, and a rogue process in a live run's
//! namespace.

mod common;
use common::*;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The swarms of this binary's tests share the machine, except the
/// cut-off test's: it measures windows of milliseconds (the waiting
/// members' markers are due within 2 g of the cut-off), which the other
/// tests' swarms, running beside it on two cores, made it miss (every
/// member woken up to 4 ms late, in CI). So it takes the machine alone;
/// the others share it among themselves.
static MACHINE: std::sync::RwLock<()> = std::sync::RwLock::new(());

fn machine_shared() -> std::sync::RwLockReadGuard<'static, ()> {
    MACHINE.read().unwrap_or_else(|e| e.into_inner())
}

fn machine_alone() -> std::sync::RwLockWriteGuard<'static, ()> {
    MACHINE.write().unwrap_or_else(|e| e.into_inner())
}

/// The `swarm-rogue` fault injector (an example of `swarm-launch`, not an
/// installed command). Look it up before starting a run: the first lookup
/// may build it.
fn rogue_binary() -> std::path::PathBuf {
    swarm_ipc::testing::example_binary("swarm-launch", "swarm-rogue")
}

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
        // Every child alive (a zombie's cmdline is empty) and stepping.
        if kids.len() == n + 1
            && kids.iter().all(|&k| !cmdline(k).is_empty())
            && partial.join("metrics.csv").is_file()
        {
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

/// [`start`] `swarm run --run-id ID -n N FLAGS --no-plots --quiet`
/// (`flags` split at white space).
fn start_run(id: &str, n: usize, flags: &str, out: &std::path::Path) -> (Child, Vec<u32>) {
    let n_text = n.to_string();
    let mut args = vec!["run", "--run-id", id, "-n", &n_text];
    args.extend(flags.split_whitespace());
    args.extend(["--no-plots", "--quiet"]);
    start(&args, out, n)
}

/// [`start_run`] a 3 s realtime run of 4 agents with `extra` flags.
fn start_realtime_4(id: &str, extra: &str, out: &std::path::Path) -> (Child, Vec<u32>) {
    start_run(
        id,
        4,
        &format!("--duration 3 --clock realtime {extra}"),
        out,
    )
}

fn find(kids: &[u32], needle: &str) -> u32 {
    *kids
        .iter()
        .find(|&&k| cmdline(k).contains(needle))
        .unwrap_or_else(|| {
            let seen: Vec<String> = kids
                .iter()
                .map(|&k| format!("{k}: {}", cmdline(k)))
                .collect();
            panic!("no child matching {needle} among {seen:?}")
        })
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

/// Runs `swarm run` of `n` agents with `flags` (in scratch directory
/// `scratch_name`, run id tagged `id_tag`), sends `sig` to agent `agent`
/// once it steps, and returns the summary of the completed run
/// ([`check_complete_after_fault`]).
fn run_with_agent_signalled(
    scratch_name: &str,
    id_tag: &str,
    n: usize,
    flags: &str,
    agent: usize,
    sig: libc::c_int,
) -> serde_json::Value {
    let out = scratch(scratch_name).join("r");
    let id = run_id(id_tag);
    let (mut child, kids) = start_run(&id, n, flags, &out);
    let pid = find(&kids, &format!("--agent {agent} "));
    // SAFETY: a signal to a process this test started (a child of its launcher).
    unsafe { libc::kill(pid as i32, sig) };
    let st = child.wait().expect("launcher");
    assert!(st.success(), "run did not complete: {st:?}");
    check_complete_after_fault(&out, n, agent)
}

#[test]
fn sigkill_of_an_agent_in_lockstep_run_completes() {
    let _machine = machine_shared();
    let flags = "--seed 2 --duration 100";
    let s = run_with_agent_signalled("kill-lockstep", "kl", 6, flags, 2, libc::SIGKILL);
    assert_eq!(s["steps"].as_u64(), Some(10_000));
}

/// Issue 16, item 14: an agent stopped by SIGTERM exits cleanly, dropping
/// its iceoryx2 node, so no dead node is left for the coordinator to find:
/// it once waited out the timeout and recorded "no plan within 5 s". A
/// dead agent is dead whatever killed it. (The timeout is 60 s here: had
/// the coordinator waited for it, the fault would say so.)
#[test]
fn sigterm_of_an_agent_is_a_death_not_a_timeout() {
    let _machine = machine_shared();
    let flags = "--seed 2 --duration 200 --agent-timeout-s 60";
    let s = run_with_agent_signalled("term-lockstep", "kt", 6, flags, 2, libc::SIGTERM);
    let causes: Vec<&str> = s["faults"]
        .as_array()
        .map(|f| {
            f.iter()
                .filter(|f| f["agent"].as_u64() == Some(2))
                .filter_map(|f| f["cause"].as_str())
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(causes, vec!["process died"], "{s}");
}

#[test]
fn sigkill_of_an_agent_in_realtime_run_completes() {
    let _machine = machine_shared();
    let flags = "--seed 3 --duration 4 --clock realtime";
    let s = run_with_agent_signalled("kill-realtime", "kr", 6, flags, 4, libc::SIGKILL);
    assert_eq!(s["steps"].as_u64(), Some(400));
}

#[test]
fn restarted_agent_rejoins_and_plans_again() {
    let _machine = machine_shared();
    let base = scratch("restart");
    let out = base.join("r");
    let id = run_id("rs");
    let (mut child, kids) = start_run(
        &id,
        5,
        "--seed 4 --duration 6 --clock realtime --restart-failed",
        &out,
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
    let _machine = machine_shared();
    let base = scratch("kill-coord");
    let out = base.join("r");
    let id = run_id("kc");
    let (mut child, kids) = start_run(&id, 5, "--duration 600 --clock realtime", &out);
    let coord = find(&kids, "swarm-coordinator");
    kill9(coord);
    let t = Instant::now();
    let agents: Vec<u32> = kids.iter().copied().filter(|&k| k != coord).collect();
    while agents.iter().any(|&a| alive(a)) && t.elapsed() < contract_bound(Duration::from_secs(5)) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        t.elapsed() < contract_bound(Duration::from_secs(2)),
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
    // Nothing half-written is left (issue 16, item 9: r.partial stayed).
    assert!(
        !base.join("r.partial").exists(),
        "the killed coordinator's partial output stayed"
    );
    assert!(!out.exists());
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

/// A rogue process of the same user in a live run's namespace: its
/// publishers and plan writers are refused and its spurious wake-ups change
/// nothing. The run is lockstep (the test once flew a realtime run and
/// compared trajectories only when no deadline was missed, so on a loaded
/// machine it checked nothing); lockstep makes the comparison with `swarm
/// sim` exact on any machine.
#[test]
fn a_rogue_process_changes_nothing() {
    let _machine = machine_shared();
    let base = scratch("rogue");
    let out = base.join("r");
    let id = run_id("rg");
    let rogue_exe = rogue_binary();
    // 30 000 lockstep steps of 4 agents: a few seconds, longer than the rogue.
    let (mut child, _) = start_run(&id, 4, "--seed 6 --duration 300", &out);
    let rogue = Command::new(&rogue_exe)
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
    assert_eq!(s["faults"].as_array().map(Vec::len), Some(0), "{s}");
    // Same trajectory as the simulator: the spurious wake-ups changed nothing.
    let sim = base.join("sim");
    let ss = sim.to_string_lossy().into_owned();
    swarm_ok(&[
        "sim",
        "-n",
        "4",
        "--seed",
        "6",
        "--duration",
        "300",
        "--out",
        &ss,
        "--no-plots",
        "--quiet",
    ]);
    let tr = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("run trajectory");
    let ts = swarm_output::Trajectory::read(&sim.join("trajectory.bin")).expect("sim trajectory");
    assert!(
        tr.states == ts.states && tr.modes == ts.modes,
        "the rogue changed the trajectory"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn every_agent_stalled_at_once_fails_and_rejoins_in_realtime() {
    let _machine = machine_shared();
    // SIGSTOP every agent for longer than three periods: each misses three
    // deadlines in a row and is declared failed, so for a while no agent is
    // active at all. After SIGCONT they plan again and must rejoin — which
    // needs the coordinator to keep draining plans with every agent failed.
    let base = scratch("stall-all");
    let out = base.join("r");
    let id = run_id("sa");
    let n = 4;
    let (child, kids) = start_realtime_4(&id, "", &out);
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

/// Issue 16, item 2: an observer that takes every free reader slot of
/// every plan board (iceoryx2 refuses the next one) must not kill agents.
/// The observer takes them while the run waits for its manual agent, so
/// no agent has connected yet: once stepping (on the corners of a cube
/// of side 0.6 m, so every agent has cluster members from step 0), every
/// agent is refused every neighbour. Each plans with those neighbours held still (they
/// once exited: "ExceedsMaxSupportedReaders"), the plans are counted as
/// `degraded_plans`, no agent fails, and none collides. The observer
/// outlives the run, so the run cannot remove its shared memory: once the
/// observer is gone, `swarm clean` does (issue 16, item 13).
#[test]
fn an_observer_hogging_every_reader_degrades_plans_and_kills_no_agent() {
    let _machine = machine_shared();
    use std::io::{BufRead, BufReader};
    let base = scratch("hog");
    let out = base.join("r");
    let id = run_id("hog");
    let rogue_exe = rogue_binary();
    let n = 4;
    let mut child = Command::new(swarm_bin())
        .args([
            "run",
            "--run-id",
            &id,
            "-n",
            "4",
            "--seed",
            "3",
            "--duration",
            "5",
            "--set",
            "init_pitch=0.6",
            "--set",
            "init_half_width=0.3",
            "--manual-agent",
            "1",
            "--no-plots",
            "--quiet",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start swarm run");
    let (cmdline, _launcher_stdout) = manual_agent_command(&mut child, 1);
    // Every plan board exists once the launcher printed it (the coordinator created them).
    let mut hog = Command::new(&rogue_exe)
        .args([
            "--run-id",
            &id,
            "--agents",
            "4",
            "--seconds",
            "120",
            "--hog-readers",
        ])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the hog");
    let mut report = String::new();
    BufReader::new(hog.stdout.take().unwrap())
        .read_line(&mut report)
        .expect("hog report");
    let report: serde_json::Value = serde_json::from_str(&report).expect("hog report parses");
    assert_eq!(report["refused"].as_u64(), Some(n as u64), "{report}");
    assert!(
        report["readers_held"].as_u64().unwrap_or(0) >= n as u64,
        "{report}"
    );
    let parts: Vec<&str> = cmdline.split_whitespace().collect();
    let mut agent = Command::new(parts[0])
        .args(&parts[1..])
        .stderr(Stdio::null())
        .spawn()
        .expect("start the manual agent");
    let st = child.wait().expect("launcher");
    let ast = agent.wait().expect("manual agent");
    // The hog is this test's own process.
    let _ = hog.kill();
    let _ = hog.wait();
    assert!(st.success(), "launcher: {st:?}");
    assert!(ast.success(), "manual agent: {ast:?}");
    let s = summary(&out);
    assert!(s["faults"].as_array().is_some_and(|f| f.is_empty()), "{s}");
    assert!(s["degraded_plans"].as_u64().unwrap_or(0) > 0, "{s}");
    assert_eq!(s["collisions"].as_u64(), Some(0), "{s}");
    // Every agent planned at every step.
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert!(
        (0..steps * n).all(|k| traj.solve_times[k].is_finite()),
        "a step without a plan"
    );
    // Its shared memory stayed while the hog held it; `swarm clean` removes it now.
    let prefix = swarm_ipc::RunNamespace::with_base(&id, swarm_ipc::namespace::FAST_ROOT_BASE)
        .expect("namespace")
        .prefix();
    let segments = || {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
            .count()
    };
    assert!(
        segments() > 0,
        "the run removed memory the hog still mapped?"
    );
    let cleaned = swarm_ok(&["clean"]);
    assert!(cleaned.contains(&format!("removed run {id}")), "{cleaned}");
    assert_eq!(segments(), 0, "swarm clean left the run's segments");
}

/// Issue 16, item 3: random bytes written into every plan board's shared
/// memory (`/dev/shm/<prefix>*.blackboard_data`, as any process of the
/// user may) while the run is paused (its coordinator SIGSTOPped, so the
/// scribble covers a known point of a lockstep run). Each agent once
/// "restarted", failed and never rejoined, and `rejected_messages` filled
/// with keys like `agent1024823997`. Now garbage is rejected under the
/// board's agent or `unknown`, no restart is recorded, and every agent
/// plans again right after.
#[test]
fn scribbled_plan_boards_are_rejected_and_every_agent_rejoins() {
    let _machine = machine_shared();
    let base = scratch("scribble");
    let out = base.join("r");
    let id = run_id("scr");
    let rogue_exe = rogue_binary();
    let n = 4;
    let (child, kids) = start_run(
        &id,
        n,
        "--seed 2 --duration 200 --agent-timeout-s 0.2",
        &out,
    );
    let coord = find(&kids, "swarm-coordinator");
    // SAFETY: SIGSTOP/SIGCONT to the coordinator this test's launcher started.
    unsafe { libc::kill(coord as i32, libc::SIGSTOP) };
    let rogue = Command::new(&rogue_exe)
        .args([
            "--run-id",
            &id,
            "--agents",
            "4",
            "--seconds",
            "0.5",
            "--scribble",
        ])
        .output()
        .expect("run the scribbler");
    // SAFETY: as above.
    unsafe { libc::kill(coord as i32, libc::SIGCONT) };
    assert!(
        rogue.status.success(),
        "{}",
        String::from_utf8_lossy(&rogue.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&rogue.stdout).expect("report");
    assert_eq!(report["files"].as_u64(), Some(n as u64), "{report}");
    assert!(
        report["bytes_written"].as_u64().unwrap_or(0) > 0,
        "{report}"
    );
    let o = child.wait_with_output().expect("launcher");
    assert!(o.status.success(), "{o:?}");
    let s = summary(&out);
    assert_eq!(s["collisions"].as_u64(), Some(0), "{s}");
    let keys: Vec<String> = s["rejected_messages"]
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    let allowed: Vec<String> = (0..n)
        .map(|i| format!("agent{i}"))
        .chain(["unknown".into()])
        .collect();
    assert!(
        keys.iter().all(|k| allowed.contains(k)),
        "garbage minted keys: {keys:?}"
    );
    let faults = s["faults"].as_array().cloned().unwrap_or_default();
    assert!(
        faults
            .iter()
            .all(|f| !f["cause"].as_str().unwrap_or("").starts_with("restarted")),
        "scribbles taken for restarts: {s}"
    );
    for i in 0..n as u64 {
        let of_i: Vec<&str> = faults
            .iter()
            .filter(|f| f["agent"].as_u64() == Some(i))
            .filter_map(|f| f["cause"].as_str())
            .collect();
        if let Some(at) = of_i.iter().rposition(|c| !c.starts_with("rejoined")) {
            assert!(
                of_i[at..].contains(&"rejoined: planning again"),
                "agent {i} did not rejoin: {s}"
            );
        }
    }
    // Every agent plans in the last 50 steps.
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    let steps = s["steps"].as_u64().unwrap() as usize;
    for i in 0..n {
        let late = ((steps - 50)..steps)
            .filter(|k| traj.solve_times[k * n + i].is_finite())
            .count();
        assert_eq!(
            late, 50,
            "agent {i} planned in {late} of the last 50 steps: {s}"
        );
    }
}

/// Issue 17: a late plan makes only its own agent miss. Six agents packed
/// on the corners of a cube of side 0.5 m (one cluster: r_cl = 0.9 m), on
/// the realtime clock with T = 200 ms. The period is long so that the
/// waiting members' marker window after the cut-off, 2 g = 0.04 T = 8 ms,
/// is far above this guest's wake-up latency: at T = 30 ms (2 g = 1.2 ms) a
/// member woken 1.3 ms after the cut-off missed in about one run of four,
/// alone on a quiet machine. The agent every other one waits for (the
/// first of the solve order) is SIGSTOPped for 900 ms, 4-5 periods: it
/// misses those steps
/// (and, after `--max-misses` = 3 in a row, is declared failed and
/// rejoins), but the members waiting for it stop waiting at the cut-off and
/// plan with its previous plan shifted, so each of them plans every step on
/// time: zero misses for all of them. (At T = 30 ms, without the cut-off
/// or without the coordinator's wake-up at it, every one of them missed the
/// same three steps and was declared failed with it.)
#[test]
fn a_stopped_agent_misses_alone_the_members_waiting_for_it_plan_on_time() {
    let _machine = machine_alone();
    let n = 6;
    let flags = "--seed 5 --duration 6 --clock realtime --set dt=0.2 \
                 --set init_pitch=0.5 --set init_half_width=0.25";
    // The agent the others wait for at the start, from the same code the
    // agents use: the one in the most members' dependency sets.
    let cfg = swarm_config::Config {
        agents: n,
        seed: 5,
        dt: 0.04,
        init_pitch: 0.5,
        init_half_width: 0.25,
        ..swarm_config::Config::default()
    };
    let states = swarm_sim::initial_states(&cfg);
    let ctl = swarm_control::Controller::new(&cfg);
    let ranks = ctl.ranks(&states);
    let (failed, previous) = (vec![false; n], vec![Vec::new(); n]);
    let view = swarm_control::StepView {
        step: 0,
        states: &states,
        ranks: &ranks,
        failed: &failed,
        previous: &previous,
    };
    let mut waiting_for = vec![0usize; n];
    let mut deps = Vec::new();
    for i in 0..n {
        ctl.dependencies_into(&view, i, &mut deps);
        for &j in &deps {
            waiting_for[j] += 1;
        }
    }
    let root = (0..n).max_by_key(|&j| waiting_for[j]).expect("agents");
    assert_eq!(waiting_for[root], n - 1, "not one cluster: {waiting_for:?}");

    let base = scratch("cutoff");
    let out = base.join("r");
    let id = run_id("co");
    let (child, kids) = start_run(&id, n, flags, &out);
    let pid = find(&kids, &format!("--agent {root} "));
    assert!(cmdline(pid).contains("swarm-agent"), "{}", cmdline(pid));
    // SAFETY: SIGSTOP/SIGCONT to an agent this test's launcher started.
    unsafe { libc::kill(pid as i32, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(900));
    // SAFETY: as above.
    unsafe { libc::kill(pid as i32, libc::SIGCONT) };
    let st = child.wait_with_output().expect("launcher");
    assert!(st.status.success(), "{st:?}");
    let s = summary(&out);
    let rows = swarm_output::read_misses(&out.join("misses.csv")).expect("misses.csv");
    let mut per_agent = vec![0u64; n];
    for r in &rows {
        per_agent[r.agent] += 1;
    }
    assert!(
        per_agent[root] >= 1,
        "the stopped agent {root} never missed: {rows:?}"
    );
    for i in (0..n).filter(|&i| i != root) {
        assert_eq!(per_agent[i], 0, "agent {i} missed: {rows:?}\n{s}");
    }
    // The summary counts the same misses, per agent and in all.
    let by_agent = s["deadline_misses_by_agent"].as_object().expect("map");
    assert_eq!(by_agent.len(), 1, "{s}");
    assert_eq!(by_agent[&root.to_string()].as_u64(), Some(per_agent[root]));
    assert_eq!(s["deadline_misses"].as_u64(), Some(rows.len() as u64));
    assert_eq!(s["collisions"].as_u64(), Some(0), "{s}");
    let _ = std::fs::remove_dir_all(&base);
}
