//! The swarm over Zenoh, end to end with the real binaries: lockstep runs
//! byte-identical to `swarm sim`; a real network hop (agents in their own
//! network namespace, joined to the coordinator's by a veth pair; as root
//! only); faults (an agent SIGKILLed mid-run found dead by liveliness, the
//! coordinator SIGKILLed and every hand-started agent gone within 2 s, a
//! second coordinator and a forger on the run's key expressions changing
//! nothing); `--manual-agent`; bad flags refused. Every test uses its own
//! run id and loopback port (or its own namespaces).

mod common;
use common::*;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The tests of this file take turns: each starts a swarm of processes over
/// TCP, and side by side on 2 cores they starved each other into timeouts.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static TURN: std::sync::Mutex<()> = std::sync::Mutex::new(());
    TURN.lock().unwrap_or_else(|p| p.into_inner())
}

fn run_id(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "z{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A TCP port on 127.0.0.1 that is free now.
fn free_port() -> u16 {
    std::net::TcpListener::bind(("127.0.0.1", 0))
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// A run key file (32 hex digits) in `dir`.
fn key_file(dir: &Path, seed: u8) -> PathBuf {
    let p = dir.join("run.key");
    let hex: String = (0..16u8)
        .map(|i| format!("{:02x}", i.wrapping_mul(37).wrapping_add(seed)))
        .collect();
    std::fs::write(&p, hex).expect("write key");
    p
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// `metrics.csv` without its timing columns (solve times).
fn metrics_without_timing(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .expect("metrics.csv")
        .lines()
        .map(|l| l.split(',').take(6).collect::<Vec<_>>().join(","))
        .collect()
}

/// The run in `r` is the simulation in `sm`, byte for byte (`metrics.csv`
/// but for its timing columns).
fn assert_same_as_sim(r: &Path, sm: &Path) {
    assert_same_flight(r, sm);
    let (mr, ms) = (metrics_without_timing(r), metrics_without_timing(sm));
    assert_eq!(mr.len(), ms.len(), "metrics.csv rows");
    assert!(mr == ms, "metrics.csv differs beyond the timing columns");
}

fn zenoh_run_and_sim(tag: &str, flags: &[&str], run_only: &[&str]) {
    let zenoh = ["--transport", "zenoh"];
    let (r, sm) = run_and_sim_in(&scratch(tag), &run_id(tag), &zenoh, flags, run_only);
    assert_same_as_sim(&r, &sm);
    let sum = summary(&r);
    assert_eq!(sum["clock"].as_str(), Some("lockstep"));
    assert!(
        sum["faults"].as_array().is_some_and(|f| f.is_empty()),
        "{sum}"
    );
}

/// Waits until the run of `base/r` steps (its `metrics.csv` exists), at most 30 s.
fn wait_until_stepping(base: &Path) {
    let partial = base.join("r.partial").join("metrics.csv");
    let t = Instant::now();
    while !partial.is_file() {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn lockstep_over_zenoh_is_byte_identical_to_sim() {
    let _turn = one_at_a_time();
    for (n, seed, dur) in [("2", "1", "4"), ("5", "3", "4"), ("10", "2", "3")] {
        for strategy in ["dsmpc", "dclf"] {
            zenoh_run_and_sim(
                &format!("eq{n}{strategy}"),
                &[
                    "-n",
                    n,
                    "--seed",
                    seed,
                    "--duration",
                    dur,
                    "--strategy",
                    strategy,
                ],
                &[],
            );
        }
    }
}

#[test]
fn lockstep_over_zenoh_in_peer_mode_with_a_tight_swarm_is_byte_identical_to_sim() {
    let _turn = one_at_a_time();
    // Agents as Zenoh peers (plans go agent to agent directly), packed so
    // that they wait for each other's plans.
    zenoh_run_and_sim(
        "peer",
        &[
            "-n",
            "6",
            "--seed",
            "4",
            "--duration",
            "3",
            "--set",
            "init_pitch=0.5",
            "--set",
            "init_half_width=1.0",
        ],
        &["--zenoh-mode", "peer"],
    );
}

/// Processes a test started by hand: killed (by pid) and reaped on drop.
#[derive(Default)]
struct Procs(Vec<(String, Child)>);

impl Procs {
    fn push(&mut self, name: &str, c: Child) -> u32 {
        let pid = c.id();
        self.0.push((name.to_string(), c));
        pid
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for (_, c) in &mut self.0 {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
    }
}

/// The resolved configuration of a hand-started run, written to `dir`.
fn config_file(dir: &Path, n: usize, seed: u64, duration: f64, realtime: bool) -> PathBuf {
    let mut cfg = swarm_config::Config {
        agents: n,
        seed,
        ..swarm_config::Config::default()
    };
    cfg.duration_s = duration;
    if realtime {
        cfg.clock = swarm_config::Clock::Realtime;
    }
    cfg.validate().expect("test configuration");
    let p = dir.join("config.toml");
    std::fs::write(&p, cfg.to_toml_string()).expect("write config");
    p
}

fn coordinator(id: &str, cfg: &Path, out: &Path, zenoh: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_swarm-coordinator"));
    c.args(["--run-id", id, "--config", &s(cfg), "--out", &s(out)])
        .args(["--transport", "zenoh"])
        .args(zenoh);
    c
}

fn agent(id: &str, i: usize, cfg: &Path, zenoh: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_swarm-agent"));
    c.args([
        "--run-id",
        id,
        "--agent",
        &i.to_string(),
        "--config",
        &s(cfg),
    ])
    .args(["--transport", "zenoh"])
    .args(zenoh);
    c
}

/// Waits for the coordinator's `READY` line on its piped stdout.
fn wait_ready(c: &mut Child) {
    let out = c.stdout.take().expect("piped stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(30) {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(50)) {
            if l.starts_with("READY") {
                return;
            }
        }
    }
    panic!("the coordinator never said READY");
}

#[test]
fn hand_started_agents_exit_within_2_s_of_the_coordinators_sigkill() {
    let _turn = one_at_a_time();
    // As on several hosts: no launcher, no pid to watch; only the
    // coordinator's liveliness token tells the agents it is gone.
    let base = scratch("zkill-coord");
    let id = run_id("kc");
    let n = 4;
    let cfg = config_file(&base, n, 1, 600.0, true);
    let key = s(&key_file(&base, 1));
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs::default();
    let mut c = coordinator(
        &id,
        &cfg,
        &base.join("r"),
        &["--zenoh-listen", &ep, "--zenoh-key-file", &key],
    )
    .stdout(Stdio::piped())
    .spawn()
    .expect("start the coordinator");
    wait_ready(&mut c);
    let coord = procs.push("coordinator", c);
    for i in 0..n {
        let a = agent(
            &id,
            i,
            &cfg,
            &["--zenoh-connect", &ep, "--zenoh-key-file", &key],
        )
        .stdout(Stdio::null())
        .spawn()
        .expect("start an agent");
        procs.push("agent", a);
    }
    // Stepping: the run directory exists once every agent said hello.
    wait_until_stepping(&base);
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: SIGKILL to the coordinator this test started.
    unsafe { libc::kill(coord as i32, libc::SIGKILL) };
    let killed = Instant::now();
    let mut codes = vec![None; n];
    while codes.iter().any(Option::is_none) && killed.elapsed() < Duration::from_secs(5) {
        for (k, (_, a)) in procs.0.iter_mut().skip(1).enumerate() {
            if codes[k].is_none() {
                if let Ok(Some(st)) = a.try_wait() {
                    codes[k] = Some((st, killed.elapsed()));
                }
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    for (i, c) in codes.iter().enumerate() {
        let (st, after) = c.unwrap_or_else(|| panic!("agent {i} outlived the coordinator by 5 s"));
        assert!(
            after < contract_bound(Duration::from_secs(2)),
            "agent {i} took {after:?}"
        );
        assert_eq!(st.code(), Some(1), "agent {i}: {st:?}");
    }
}

#[test]
fn an_agent_sigkilled_mid_run_is_found_dead_through_liveliness() {
    let _turn = one_at_a_time();
    let base = scratch("zkill-agent");
    let out = base.join("r");
    let id = run_id("ka");
    let n = 6;
    let mut child = Command::new(swarm_bin())
        .args([
            "run",
            "--transport",
            "zenoh",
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
            "--out",
            &s(&out),
        ])
        .stdout(Stdio::null())
        .spawn()
        .expect("start swarm run");
    let partial = base.join("r.partial").join("metrics.csv");
    let t = Instant::now();
    let kids = loop {
        let kids = children_of(child.id());
        if kids.len() == n + 1 && partial.is_file() {
            break kids;
        }
        if t.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("run did not start: {kids:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(300));
    let victim = kids
        .iter()
        .copied()
        .find(|&k| {
            std::fs::read(format!("/proc/{k}/cmdline"))
                .map(|b| {
                    String::from_utf8_lossy(&b)
                        .replace('\0', " ")
                        .contains("--agent 2 ")
                })
                .unwrap_or(false)
        })
        .expect("agent 2");
    // SAFETY: SIGKILL to an agent this test's launcher started.
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let st = child.wait().expect("launcher");
    assert!(st.success(), "run did not complete: {st:?}");
    let sum = summary(&out);
    assert_eq!(sum["steps"].as_u64(), Some(10_000));
    assert_eq!(sum["collisions"].as_u64(), Some(0), "{sum}");
    let faults = sum["faults"].as_array().expect("faults");
    let f = faults
        .iter()
        .find(|f| f["agent"].as_u64() == Some(2))
        .unwrap_or_else(|| panic!("no fault for agent 2: {sum}"));
    // Through liveliness, not the 5 s plan timeout.
    assert_eq!(f["cause"].as_str(), Some("process died"), "{sum}");
    let k = f["step"].as_u64().unwrap() as usize;
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    for step in (k + 1)..10_000 {
        assert_eq!(
            traj.modes[step * n + 2],
            1,
            "the dead UAV moved at step {step}"
        );
    }
}

/// A forger on the run's network: reads every broadcast and answers it,
/// for every agent, with a plan that passes validation (the exact rollout
/// of its modes from the measured state) and a broadcast of the next step
/// with every UAV moved, tagged with no key, a wrong key, or zeros.
struct Forged {
    broadcasts_seen: u64,
    plans_sent: u64,
    states_sent: u64,
}

fn forge(run: &str, endpoint: &str, cfg: &swarm_config::Config, stop: &AtomicBool) -> Forged {
    use swarm_zenoh::zenoh::{self, Wait};
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    // The listener accepts TCP before the coordinator's session answers a
    // handshake, and a client tries once: retry for a while.
    let t = Instant::now();
    let session = loop {
        match zenoh::open(c.clone()).wait() {
            Ok(s) => break s,
            Err(e) if t.elapsed() > Duration::from_secs(20) => panic!("forger session: {e}"),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    };
    let keys = swarm_zenoh::Keys::new(run).unwrap();
    // A ring, not the default FIFO: the forger's own forged broadcasts reach
    // its own subscriber, and a full FIFO would block its put for good.
    let sub = session
        .declare_subscriber(keys.state())
        .with(zenoh::handlers::RingChannel::new(64))
        .wait()
        .expect("forger subscriber");
    let wrong = swarm_zenoh::RunKey::from_bytes([0x5a; 16]);
    let model = swarm_control::model_params(cfg);
    let mut f = Forged {
        broadcasts_seen: 0,
        plans_sent: 0,
        states_sent: 0,
    };
    while !stop.load(Ordering::Relaxed) {
        let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        let Some(msg) = swarm_zenoh::wire::state_from_bytes(&sample.payload().to_bytes()) else {
            continue;
        };
        if msg.is_stop() {
            break;
        }
        f.broadcasts_seen += 1;
        let h = msg.horizon as usize;
        for i in 0..msg.n_agents as usize {
            let mut p = swarm_ipc::PlanMsg::ZERO;
            p.step = msg.step;
            p.agent = i as u32;
            p.horizon = h as u32;
            p.pid = 4242;
            p.state = msg.agents[i].state;
            let mut x = p.state;
            for t in 0..h {
                let m = ((msg.step as usize + i + t) % 13 + 1) as u8;
                p.modes[t] = m;
                x = swarm_model::step(&x, swarm_model::Mode::new(m).unwrap(), &model);
                p.predicted[t] = x;
            }
            let key = keys.plan(i);
            let bytes = swarm_zenoh::wire::plan_bytes(&p).to_vec();
            let tag = match f.plans_sent % 3 {
                0 => None,
                1 => Some(wrong.tag(&key, &bytes).to_vec()),
                _ => Some(vec![0u8; 16]),
            };
            let put = session.put(&key, bytes);
            let r = match tag {
                Some(t) => put.attachment(t).wait(),
                None => put.wait(),
            };
            if r.is_ok() {
                f.plans_sent += 1;
            }
        }
        let mut next = msg.clone();
        next.step += 1;
        for a in next.agents.iter_mut() {
            a.state[0] += 0.5;
        }
        let bytes = swarm_zenoh::wire::state_bytes(&next).to_vec();
        let tag = wrong.tag(&keys.state(), &bytes).to_vec();
        if session
            .put(keys.state(), bytes)
            .attachment(tag)
            .wait()
            .is_ok()
        {
            f.states_sent += 1;
        }
    }
    f
}

#[test]
fn a_forger_and_a_second_coordinator_change_nothing() {
    let _turn = one_at_a_time();
    let base = scratch("zrogue");
    let out = base.join("r");
    let id = run_id("rg");
    let key = key_file(&base, 7);
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    // Packed, so that the agents read each other's plans too.
    let flags = [
        "-n",
        "4",
        "--seed",
        "6",
        "--duration",
        "30",
        "--set",
        "init_pitch=0.5",
        "--set",
        "init_half_width=1.0",
    ];
    let mut run = Command::new(swarm_bin())
        .args(["run", "--transport", "zenoh", "--run-id", &id])
        .args(["--zenoh-listen", &ep, "--zenoh-key-file", &s(&key)])
        .args(["--out", &s(&out), "--no-plots", "--quiet"])
        .args(flags)
        .stdout(Stdio::null())
        .spawn()
        .expect("start swarm run");
    let t = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the coordinator never listened"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut cfg = swarm_config::Config {
        agents: 4,
        seed: 6,
        init_pitch: 0.5,
        init_half_width: 1.0,
        ..swarm_config::Config::default()
    };
    cfg.duration_s = 30.0;
    let stop = Arc::new(AtomicBool::new(false));
    let forger = {
        let (id, ep, cfg, stop) = (id.clone(), ep.clone(), cfg.clone(), stop.clone());
        std::thread::spawn(move || forge(&id, &ep, &cfg, &stop))
    };
    // A second coordinator of the same run, with the run's own key, once
    // the first is stepping (two started at the same moment may both
    // refuse: crates/zenoh-transport/tests/coordinators.rs).
    wait_until_stepping(&base);
    let cfg_path = config_file(&base, 4, 6, 30.0, false);
    let second = coordinator(
        &id,
        &cfg_path,
        &base.join("second"),
        &[
            "--zenoh-mode",
            "client",
            "--zenoh-connect",
            &ep,
            "--zenoh-key-file",
            &s(&key),
        ],
    )
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .output()
    .expect("run a second coordinator");
    let st = run.wait().expect("launcher");
    stop.store(true, Ordering::Relaxed);
    let forged = forger.join().expect("forger");
    assert!(st.success(), "the run failed: {st:?}");
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "second coordinator: {err}");
    assert!(err.contains("another coordinator"), "{err}");
    assert!(!base.join("second").exists() && !base.join("second.partial").exists());
    assert!(
        forged.broadcasts_seen >= 10 && forged.plans_sent >= 40 && forged.states_sent >= 10,
        "the forger barely acted: {} broadcasts, {} plans, {} broadcasts sent",
        forged.broadcasts_seen,
        forged.plans_sent,
        forged.states_sent
    );
    // The coordinator saw the forged plans and dropped them...
    let sum = summary(&out);
    let dropped: u64 = sum["rejected_messages"]
        .as_object()
        .map(|m| {
            m.iter()
                .filter(|(k, _)| k.contains("unauthenticated"))
                .filter_map(|(_, v)| v.as_u64())
                .sum()
        })
        .unwrap_or(0);
    assert!(
        dropped >= 10,
        "forged plans not seen by the coordinator: {sum}"
    );
    assert!(
        sum["faults"].as_array().is_some_and(|f| f.is_empty()),
        "{sum}"
    );
    // ... and the trajectory is the simulator's.
    let sm = base.join("sim");
    sim_quietly(&sm, &flags);
    assert_same_as_sim(&out, &sm);
}

#[test]
fn manual_agent_over_zenoh_end_to_end() {
    let _turn = one_at_a_time();
    let base = scratch("zmanual");
    let out = base.join("m");
    let id = run_id("man");
    let mut child = Command::new(swarm_bin())
        .args([
            "run",
            "--transport",
            "zenoh",
            "--run-id",
            &id,
            "-n",
            "3",
            "--seed",
            "5",
            "--duration",
            "2",
            "--manual-agent",
            "1",
            "--no-plots",
            "--quiet",
            "--out",
            &s(&out),
        ])
        .stdout(Stdio::piped())
        .spawn()
        .expect("start swarm run");
    let (cmdline, _launcher_stdout) = manual_agent_command(&mut child, 1);
    assert!(
        cmdline.contains("--transport zenoh") && cmdline.contains("--zenoh-connect"),
        "{cmdline}"
    );
    let parts: Vec<&str> = cmdline.split_whitespace().collect();
    let mut agent = Command::new(parts[0])
        .args(&parts[1..])
        .spawn()
        .expect("start the printed command");
    let st = child.wait().expect("launcher");
    let ast = agent.wait().expect("manual agent");
    assert!(st.success() && ast.success(), "{st:?} {ast:?}");
    let sm = base.join("sim");
    sim_quietly(&sm, &["-n", "3", "--seed", "5", "--duration", "2"]);
    assert_same_as_sim(&out, &sm);
}

#[test]
fn bad_zenoh_flags_are_refused_naming_the_value() {
    let _turn = one_at_a_time();
    let base = scratch("zflags");
    let out = base.join("never");
    let o = s(&out);
    let missing = s(&base.join("no-such.key"));
    let bad_key = base.join("bad.key");
    std::fs::write(&bad_key, "not a key").unwrap();
    let bk = s(&bad_key);
    for (args, needle) in [
        (
            vec!["--zenoh-listen", "tcp/127.0.0.1:7447"],
            "--zenoh-listen",
        ),
        (
            vec!["--transport", "zenoh", "--zenoh-listen", "bogus"],
            "bogus",
        ),
        (
            vec!["--transport", "zenoh", "--zenoh-connect", "udp/1.2.3.4:5"],
            "udp/1.2.3.4:5",
        ),
        (
            vec!["--transport", "zenoh", "--zenoh-key-file", &missing],
            "no-such.key",
        ),
        (
            vec!["--transport", "zenoh", "--zenoh-key-file", &bk],
            "32 hex digits",
        ),
        (vec!["--transport", "carrier-pigeon"], "carrier-pigeon"),
    ] {
        let mut a = vec!["run", "-n", "2", "--duration", "1", "--out", &o, "--quiet"];
        a.extend_from_slice(&args);
        let r = swarm(&a);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "output written for {args:?}");
    }
    // The processes refuse the same way on their own.
    let cfg = config_file(&base, 2, 1, 1.0, false);
    let r = Command::new(env!("CARGO_BIN_EXE_swarm-agent"))
        .args(["--run-id", "x", "--agent", "0", "--config", &s(&cfg)])
        .args(["--transport", "zenoh", "--zenoh-connect", "tcp/127.0.0.1:1"])
        .output()
        .expect("agent");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{err}");
    assert!(err.contains("--zenoh-key-file"), "{err}");
}

/// A `ZENOH_RUNTIME` that Zenoh cannot read made every process panic
/// (exit 101) as it opened its session; it is now refused before anything
/// starts, naming the value, by `swarm run` and by each process alone.
#[test]
fn a_bad_zenoh_runtime_variable_is_refused_naming_the_value() {
    let _turn = one_at_a_time();
    let base = scratch("zruntime");
    let out = base.join("never");
    let key = key_file(&base, 7);
    let cfg = config_file(&base, 2, 1, 1.0, false);
    for value in ["garbage", "(rx: (worker_threads: 0))"] {
        let r = Command::new(swarm_bin())
            .args([
                "run",
                "-n",
                "2",
                "--duration",
                "1",
                "--quiet",
                "--out",
                &s(&out),
            ])
            .args(["--transport", "zenoh"])
            .env("ZENOH_RUNTIME", value)
            .output()
            .expect("swarm run");
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{value}: {err}");
        assert!(
            err.contains("ZENOH_RUNTIME") && err.contains(value) && !err.contains("panicked"),
            "{value}: {err}"
        );
        assert!(!out.exists(), "output written under {value}");
        let zenoh = ["--zenoh-key-file", &s(&key)];
        let port = format!("tcp/127.0.0.1:{}", free_port());
        for (who, mut c) in [
            ("coordinator", {
                let mut c = coordinator("zr", &cfg, &out, &zenoh);
                c.args(["--zenoh-listen", &port]);
                c
            }),
            ("agent", {
                let mut c = agent("zr", 0, &cfg, &zenoh);
                c.args(["--zenoh-connect", &port]);
                c
            }),
        ] {
            let r = c.env("ZENOH_RUNTIME", value).output().expect(who);
            let err = String::from_utf8_lossy(&r.stderr);
            assert_eq!(r.status.code(), Some(2), "{who} under {value}: {err}");
            assert!(
                err.contains(value) && !err.contains("panicked"),
                "{who}: {err}"
            );
        }
        assert!(!out.exists(), "output written under {value}");
    }
}

/// Network namespaces and a veth pair, removed on drop (a veth still in
/// the root namespace too, should the test fail before moving it).
struct Netns {
    names: Vec<String>,
    links: Vec<String>,
}

impl Drop for Netns {
    fn drop(&mut self) {
        for l in &self.links {
            let _ = Command::new("ip")
                .args(["link", "del", l])
                .stderr(Stdio::null())
                .status();
        }
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

fn ip(args: &[&str]) {
    let o = Command::new("ip").args(args).output().expect("run ip");
    assert!(
        o.status.success(),
        "ip {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_swarm_across_a_veth_pair_is_byte_identical_to_sim() {
    let _turn = one_at_a_time();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!(
            "skipped: a_swarm_across_a_veth_pair_is_byte_identical_to_sim needs root \
             (it creates two network namespaces and a veth pair); CI runs it as root"
        );
        return;
    }
    assert!(
        Command::new("ip").arg("-V").output().is_ok(),
        "the veth test needs the `ip` command (Debian package iproute2; .ci/run installs it)"
    );
    let tag = std::process::id() % 100_000;
    static N: AtomicU64 = AtomicU64::new(0);
    let k = N.fetch_add(1, Ordering::Relaxed);
    let (nc, na) = (format!("sw18c{tag}-{k}"), format!("sw18a{tag}-{k}"));
    let (vc, va) = (format!("swc{tag}"), format!("swa{tag}"));
    let net = 16 + (tag % 200);
    let (addr_c, addr_a) = (format!("10.77.{net}.1"), format!("10.77.{net}.2"));
    ip(&["netns", "add", &nc]);
    let _guard_c = Netns {
        names: vec![nc.clone()],
        links: Vec::new(),
    };
    ip(&["netns", "add", &na]);
    let _guard_a = Netns {
        names: vec![na.clone()],
        links: Vec::new(),
    };
    ip(&["link", "add", &vc, "type", "veth", "peer", "name", &va]);
    let _guard_link = Netns {
        names: Vec::new(),
        links: vec![vc.clone()],
    };
    ip(&["link", "set", &vc, "netns", &nc]);
    ip(&["link", "set", &va, "netns", &na]);
    for (ns, dev, addr) in [(&nc, &vc, &addr_c), (&na, &va, &addr_a)] {
        ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev]);
        ip(&["-n", ns, "link", "set", dev, "up"]);
        ip(&["-n", ns, "link", "set", "lo", "up"]);
    }
    let base = scratch("zveth");
    let id = run_id("veth");
    let n = 5;
    let cfg = config_file(&base, n, 3, 3.0, false);
    let key = s(&key_file(&base, 3));
    let out = base.join("r");
    let listen = format!("tcp/{addr_c}:7447");
    let mut procs = Procs::default();
    let mut c = Command::new("ip");
    c.args(["netns", "exec", &nc])
        .arg(env!("CARGO_BIN_EXE_swarm-coordinator"))
        .args(["--run-id", &id, "--config", &s(&cfg), "--out", &s(&out)])
        .args(["--transport", "zenoh", "--zenoh-listen", &listen])
        .args(["--zenoh-key-file", &key])
        .stdout(Stdio::piped());
    let mut coord = c.spawn().expect("start the coordinator in its namespace");
    wait_ready(&mut coord);
    procs.push("coordinator", coord);
    for i in 0..n {
        let a = Command::new("ip")
            .args(["netns", "exec", &na])
            .arg(env!("CARGO_BIN_EXE_swarm-agent"))
            .args([
                "--run-id",
                &id,
                "--agent",
                &i.to_string(),
                "--config",
                &s(&cfg),
            ])
            .args(["--transport", "zenoh", "--zenoh-mode", "client"])
            .args(["--zenoh-connect", &listen, "--zenoh-key-file", &key])
            .stdout(Stdio::null())
            .spawn()
            .expect("start an agent in the other namespace");
        procs.push("agent", a);
    }
    let t = Instant::now();
    let mut done = vec![false; procs.0.len()];
    while done.iter().any(|d| !d) {
        for (k, (name, c)) in procs.0.iter_mut().enumerate() {
            if !done[k] {
                if let Ok(Some(st)) = c.try_wait() {
                    assert!(st.success(), "{name} failed: {st:?}");
                    done[k] = true;
                }
            }
        }
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "the run did not finish"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The plans and broadcasts crossed the veth pair.
    let tx = Command::new("ip")
        .args(["netns", "exec", &na, "cat"])
        .arg(format!("/sys/class/net/{va}/statistics/tx_bytes"))
        .output()
        .expect("read the veth counters");
    let tx: u64 = String::from_utf8_lossy(&tx.stdout)
        .trim()
        .parse()
        .unwrap_or(0);
    assert!(
        tx > 300 * n as u64 * 480,
        "only {tx} bytes left the agents' namespace"
    );
    let sm = base.join("sim");
    sim_quietly(&sm, &["--config", &s(&cfg)]);
    assert_same_as_sim(&out, &sm);
}

/// Whether `python3` imports the Zenoh bindings of the crate's version
/// (`pip install -r tools/requirements.txt`).
fn python_zenoh() -> Result<(), String> {
    let o = Command::new("python3")
        .args([
            "-c",
            "import zenoh, importlib.metadata as m; print(m.version('eclipse-zenoh'))",
        ])
        .output()
        .map_err(|e| format!("no python3: {e}"))?;
    let v = String::from_utf8_lossy(&o.stdout).trim().to_string();
    if !o.status.success() {
        return Err(format!(
            "python3 cannot import zenoh: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    if v != "1.10.2" {
        return Err(format!("eclipse-zenoh {v} installed, the crate is 1.10.2"));
    }
    Ok(())
}

#[test]
fn the_python_reader_reads_a_live_run_and_tells_forged_from_authentic() {
    let _turn = one_at_a_time();
    if let Err(why) = python_zenoh() {
        // CI installs the bindings (.ci/run); there the test must run.
        assert!(
            std::env::var_os("CI").is_none(),
            "{why} (.ci/run installs tools/requirements.txt)"
        );
        eprintln!(
            "skipped: the_python_reader_reads_a_live_run_and_tells_forged_from_authentic: {why}; \
             pip install -r tools/requirements.txt"
        );
        return;
    }
    let base = scratch("zpython");
    let id = run_id("py");
    let key = key_file(&base, 9);
    let wrong = base.join("wrong.key");
    std::fs::write(&wrong, "ffeeddccbbaa99887766554433221100").unwrap();
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut run = Command::new(swarm_bin())
        .args(["run", "--transport", "zenoh", "--run-id", &id])
        .args(["--zenoh-listen", &ep, "--zenoh-key-file", &s(&key)])
        .args(["-n", "3", "--duration", "60", "--clock", "realtime"])
        .args(["--out", &s(&base.join("r")), "--no-plots", "--quiet"])
        .stdout(Stdio::null())
        .spawn()
        .expect("start swarm run");
    let partial = base.join("r.partial").join("metrics.csv");
    let t = Instant::now();
    while !partial.is_file() {
        if t.elapsed() > Duration::from_secs(30) {
            let _ = run.kill();
            let _ = run.wait();
            panic!("the run never started");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let reader = concat!(env!("CARGO_MANIFEST_DIR"), "/../tools/read_zenoh.py");
    let read = |k: &Path| {
        Command::new("python3")
            .arg(reader)
            .args(["--connect", &ep, "--run-id", &id, "--count", "3"])
            .args(["--key-file", &s(k)])
            .output()
            .expect("run tools/read_zenoh.py")
    };
    let good = read(&key);
    let bad = read(&wrong);
    // SAFETY: SIGTERM to the launcher this test started.
    unsafe { libc::kill(run.id() as i32, libc::SIGTERM) };
    let _ = run.wait();
    let out = String::from_utf8_lossy(&good.stdout);
    assert!(
        good.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&good.stderr)
    );
    assert!(out.contains("alive: 4 tokens"), "{out}");
    assert!(
        out.contains("swarm/") && out.contains("/alive/coordinator"),
        "{out}"
    );
    let steps: Vec<u64> = out
        .lines()
        .filter(|l| l.starts_with("step ") && l.contains("n 3 command 0 [authentic]"))
        .filter_map(|l| l.split_whitespace().nth(1)?.parse().ok())
        .collect();
    assert_eq!(steps.len(), 3, "{out}");
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "{out}");
    let bad_out = String::from_utf8_lossy(&bad.stdout);
    assert!(bad.status.success(), "{bad_out}");
    assert!(
        bad_out.lines().filter(|l| l.contains("[FORGED]")).count() >= 3
            && !bad_out.contains("[authentic]"),
        "{bad_out}"
    );
}
