//! Real multi-process tests with the `ipc-echo` agent stub.

use std::process::{Child, Command as Proc, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use swarm_ipc::testing::{echo_plan, stamped, test_agents};
use swarm_ipc::*;

const T: Duration = Duration::from_secs(10);

/// The `ipc-echo` stub (an example of this package, not an installed
/// command).
fn echo_binary() -> std::path::PathBuf {
    swarm_ipc::testing::example_binary("swarm-ipc", "ipc-echo")
}

/// Kills (by PID, only the children it spawned) whatever is still running
/// when dropped — on test failure too.
struct Children(Vec<Option<Child>>);

impl Children {
    fn spawn(ns: &RunNamespace, n: usize, agents: impl IntoIterator<Item = usize>) -> Self {
        let mut c = Children(Vec::new());
        for i in agents {
            c.add(ns, n, i);
        }
        c
    }
    fn add(&mut self, ns: &RunNamespace, n: usize, i: usize) {
        let child = Proc::new(echo_binary())
            .args([
                "--run-id",
                ns.run_id(),
                "--agent",
                &i.to_string(),
                "--agents",
                &n.to_string(),
            ])
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn ipc-echo");
        self.0.push(Some(child));
    }
    fn pid(&self, k: usize) -> i32 {
        self.0[k].as_ref().unwrap().id() as i32
    }
    fn wait(&mut self, k: usize, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        let child = self.0[k].as_mut().unwrap();
        loop {
            if let Some(st) = child.try_wait().unwrap() {
                self.0[k] = None;
                return st;
            }
            assert!(
                Instant::now() < deadline,
                "child {k} did not exit in {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for c in self.0.iter_mut().flatten() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn sent(step: u64, horizon: u32, n: usize) -> SwarmStateMsg {
    let mut s = SwarmStateMsg::ZERO;
    s.step = step;
    s.n_agents = n as u32;
    s.horizon = horizon;
    s.agents[..n].copy_from_slice(&test_agents(step, n));
    s
}

/// One lockstep step: publish, wake all, collect exactly the `expect` agents' plans.
fn step(coord: &mut CoordinatorPorts, k: u64, n: usize, expect: &[usize]) -> Vec<PlanMsg> {
    coord
        .publish_state(k, 8, Command::Plan, &test_agents(k, n))
        .unwrap();
    coord.wake_all().unwrap();
    let mut plans = Vec::new();
    let t0 = Instant::now();
    while plans.len() < expect.len() {
        coord.drain_plans(&mut plans).unwrap();
        if plans.len() < expect.len() {
            assert!(t0.elapsed() < T, "step {k}: only {plans:?}");
            coord.wait_woken(T).unwrap();
        }
    }
    let want = sent(k, 8, n);
    let mut got: Vec<usize> = plans.iter().map(|p| p.agent as usize).collect();
    got.sort();
    assert_eq!(got, expect, "step {k}: one reply per agent");
    for p in &plans {
        assert_ne!(p.pid, 0, "step {k}: a plan carries its writer's pid");
        assert_ne!(p.pid, std::process::id(), "step {k}: written by the agent");
        assert_eq!(
            *p,
            stamped(echo_plan(&want, p.agent as usize), p.pid),
            "step {k}: reply of {}",
            p.agent
        );
    }
    plans
}

#[test]
fn five_processes_200_lockstep_steps() {
    let ns = RunNamespace::unique("mp-echo5");
    let n = 5;
    let mut coord = CoordinatorPorts::create(&ns, n).unwrap();
    let mut kids = Children::spawn(&ns, n, 0..n);
    coord.wait_for_agents(T).unwrap();
    let all: Vec<usize> = (0..n).collect();
    let t0 = Instant::now();
    for k in 0..200 {
        step(&mut coord, k, n, &all);
    }
    let dt = t0.elapsed();
    eprintln!(
        "5 processes, 200 lockstep steps: {dt:?} ({:?}/step)",
        dt / 200
    );
    coord
        .publish_state(200, 8, Command::Stop, &test_agents(200, n))
        .unwrap();
    coord.wake_all().unwrap();
    for k in 0..n {
        let st = kids.wait(k, T);
        assert!(st.success(), "agent {k}: {st}");
    }
    let report = ns.cleanup();
    assert_eq!(
        report.dead, 0,
        "clean exits leave no dead nodes: {report:?}"
    );
    drop(coord);
    ns.remove_files().unwrap();
    assert!(ns.leftover_files().is_empty());
}

#[test]
fn sigkilled_agent_is_cleaned_up_and_restarted() {
    let ns = RunNamespace::unique("mp-kill");
    let n = 2;
    let mut coord = CoordinatorPorts::create(&ns, n).unwrap();
    let mut kids = Children::spawn(&ns, n, 0..n);
    coord.wait_for_agents(T).unwrap();
    for k in 0..3 {
        step(&mut coord, k, n, &[0, 1]);
    }
    // Step 3: let both answer, then SIGKILL agent 1 before draining.
    coord
        .publish_state(3, 8, Command::Plan, &test_agents(3, n))
        .unwrap();
    coord.wake_all().unwrap();
    let t0 = Instant::now();
    while t0.elapsed() < T {
        coord.wait_woken(Duration::from_millis(50)).unwrap();
        // both replies are queued once two wake-ups were seen; just give them time
        if t0.elapsed() > Duration::from_millis(300) {
            break;
        }
    }
    unsafe { libc::kill(kids.pid(1), libc::SIGKILL) };
    let st = kids.wait(1, T);
    assert!(!st.success());
    let mut plans = Vec::new();
    coord.drain_plans(&mut plans).unwrap();
    let mut got: Vec<u32> = plans.iter().map(|p| p.agent).collect();
    got.sort();
    assert_eq!(
        got,
        vec![0, 1],
        "a plan sent before the SIGKILL is still received"
    );

    // The dead writer still occupies the single writer slot.
    assert_eq!(coord.connected_publishers(), 2);
    // Waking a dead agent does not fail the others.
    coord
        .publish_state(4, 8, Command::Plan, &test_agents(4, n))
        .unwrap();
    let reached = coord.wake_all().unwrap();
    eprintln!("wake_all with one SIGKILLed agent reached {reached} listener(s)");
    let mut plans = Vec::new();
    let t0 = Instant::now();
    while plans.is_empty() {
        coord.drain_plans(&mut plans).unwrap();
        assert!(t0.elapsed() < T);
        if plans.is_empty() {
            coord.wait_woken(T).unwrap();
        }
    }
    assert_eq!(plans.len(), 1);
    assert_eq!(plans[0].agent, 0);

    let report = ns.cleanup();
    eprintln!("cleanup after SIGKILL: {report:?}");
    assert_eq!(report.dead, 1, "{report:?}");
    assert_eq!(report.cleaned, 1, "{report:?}");
    assert_eq!(coord.connected_publishers(), 1);

    // Restart agent 1: it attaches again (new hello) and answers.
    kids.add(&ns, n, 1);
    let t0 = Instant::now();
    while coord.hello_count(1) < 2 {
        assert!(t0.elapsed() < T, "restarted agent 1 did not say hello");
        coord.wait_woken(T).unwrap();
        let mut buf = Vec::new();
        coord.drain_plans(&mut buf).unwrap();
    }
    for k in 5..10 {
        step(&mut coord, k, n, &[0, 1]);
    }
    // Kill the restarted agent 1 too and restart it at once, without an
    // explicit cleanup: AgentPorts::open cleans the dead predecessor itself.
    unsafe { libc::kill(kids.pid(2), libc::SIGKILL) };
    assert!(!kids.wait(2, T).success());
    kids.add(&ns, n, 1);
    let t0 = Instant::now();
    while coord.hello_count(1) < 3 {
        assert!(
            t0.elapsed() < T,
            "second restart of agent 1 did not say hello"
        );
        coord.wait_woken(T).unwrap();
        let mut buf = Vec::new();
        coord.drain_plans(&mut buf).unwrap();
    }
    assert_eq!(coord.connected_publishers(), 2);
    for k in 10..15 {
        step(&mut coord, k, n, &[0, 1]);
    }
    coord
        .publish_state(15, 8, Command::Stop, &test_agents(15, n))
        .unwrap();
    coord.wake_all().unwrap();
    assert!(kids.wait(0, T).success());
    assert!(kids.wait(3, T).success());
    drop(coord);
    ns.remove_files().unwrap();
    assert!(ns.leftover_files().is_empty(), "{:?}", ns.leftover_files());
}

#[test]
fn sigterm_and_sigint_end_waits_cleanly() {
    let ns = RunNamespace::unique("mp-signal");
    let n = 2;
    let coord_ports = CoordinatorPorts::create(&ns, n);
    let mut coord = coord_ports.unwrap();
    let mut kids = Children::spawn(&ns, n, 0..n);
    coord.wait_for_agents(T).unwrap();
    step(&mut coord, 0, n, &[0, 1]);
    // Both children now block in wait_state; their handler is installed.
    for (k, sig) in [(0, libc::SIGTERM), (1, libc::SIGINT)] {
        let t0 = Instant::now();
        unsafe { libc::kill(kids.pid(k), sig) };
        let st = kids.wait(k, Duration::from_secs(3));
        eprintln!("signal {sig}: child exited {st} after {:?}", t0.elapsed());
        assert!(st.success(), "signal {sig}: {st}");
    }
    let report = ns.cleanup();
    assert_eq!(report.dead, 0, "Drop ran in the children: {report:?}");
    drop(coord);
    ns.remove_files().unwrap();
}

#[test]
fn an_agent_killed_more_often_than_it_has_plan_slots_cannot_rejoin() {
    // iceoryx2 0.10 never gives a SIGKILLed writer's blackboard entry back:
    // each restart writes the next plan slot, and the coordinator follows
    // it up (a new pid each time). With every slot held the next process
    // is refused with an error that says why.
    let ns = RunNamespace::unique("mp-slots");
    let n = 1;
    let mut coord = CoordinatorPorts::create(&ns, n).unwrap();
    let mut kids = Children(Vec::new());
    for life in 0..PLAN_SLOTS as usize {
        kids.add(&ns, n, 0);
        let t0 = Instant::now();
        while coord.hello_count(0) < life as u32 + 1 {
            assert!(t0.elapsed() < T, "life {life}: no hello");
            coord.wait_woken(Duration::from_millis(50)).unwrap();
            coord.drain_plans(&mut Vec::new()).unwrap();
        }
        unsafe { libc::kill(kids.pid(life), libc::SIGKILL) };
        assert!(!kids.wait(life, T).success());
    }
    assert_eq!(coord.hello_count(0) as u64, PLAN_SLOTS);
    let out = Proc::new(echo_binary())
        .args(["--run-id", ns.run_id(), "--agent", "0", "--agents", "1"])
        .stdin(Stdio::null())
        .output()
        .expect("run ipc-echo");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a ninth life was accepted: {err}");
    assert!(
        err.contains("all 8 plan slots are held by killed predecessors"),
        "{err}"
    );
    drop(coord);
    ns.cleanup();
    ns.remove_files().unwrap();
    assert!(ns.leftover_files().is_empty(), "{:?}", ns.leftover_files());
}
