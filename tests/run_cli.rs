//! `swarm run` end to end: real coordinator and agent processes over
//! iceoryx2, each test in its own namespace (unique run id) and directory.

mod common;
use common::*;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A run id (iceoryx2 namespace) unique per call: the test process's PID
/// and the counter of `tests/common`, so two calls with one tag differ.
fn run_id(tag: &str) -> String {
    format!("t{}-{tag}-{}", std::process::id(), unique())
}

/// `swarm run` and `swarm sim` with the same flags; returns (run dir, sim dir).
fn run_and_sim(tag: &str, flags: &[&str]) -> (std::path::PathBuf, std::path::PathBuf) {
    run_and_sim_with(tag, flags, &[])
}

/// Like [`run_and_sim`], with `run_only` flags for `swarm run` alone.
fn run_and_sim_with(
    tag: &str,
    flags: &[&str],
    run_only: &[&str],
) -> (std::path::PathBuf, std::path::PathBuf) {
    run_and_sim_in(&scratch(tag), &run_id(tag), &[], flags, run_only)
}

#[test]
fn lockstep_run_is_bit_identical_to_sim() {
    for (n, seeds, dur) in [("2", [1, 2], "4"), ("5", [1, 3], "4"), ("10", [2, 5], "3")] {
        for seed in seeds {
            for strategy in ["dsmpc", "dclf"] {
                let seed_s = seed.to_string();
                let (r, s) = run_and_sim(
                    &format!("eq{n}{strategy}{seed}"),
                    &[
                        "-n",
                        n,
                        "--seed",
                        &seed_s,
                        "--duration",
                        dur,
                        "--strategy",
                        strategy,
                    ],
                );
                assert_same_flight(&r, &s);
                let sum = summary(&r);
                assert_eq!(sum["clock"].as_str(), Some("lockstep"));
                assert_eq!(sum["n_agents"].as_u64(), Some(n.parse().unwrap()));
            }
        }
    }
}

#[test]
fn lockstep_equality_holds_for_other_options() {
    let options: [&[&str]; 9] = [
        &["--set", "lower_index=shifted-plan"],
        // Pair weights: every agent process computes every agent's weight.
        &["--set", "far_field_pairs=symmetric"],
        &["--set", "solve_order=outside-in"],
        &["--set", "far_field_norm=none"],
        &["--set", "far_field_norm=first-moment"],
        &["--policy", "single-switch"],
        // Disturbances and measurement noise (docs/robustness.md): the
        // truth integration and the measurement are one code path.
        &[
            "--set",
            "disturbance=gust",
            "--set",
            "disturbance_magnitude=0.05",
            "--set",
            "gust_mean_s=0.3",
        ],
        &[
            "--set",
            "disturbance=uniform",
            "--set",
            "disturbance_magnitude=0.08",
            "--set",
            "noise=gaussian",
            "--set",
            "noise_magnitude=0.02",
        ],
        &[
            "--set",
            "disturbance=gaussian",
            "--set",
            "disturbance_magnitude=0.05",
            "--set",
            "noise=uniform",
            "--set",
            "noise_magnitude=0.01",
            "--strategy",
            "dclf",
        ],
    ];
    for (k, extra) in options.iter().enumerate() {
        let mut flags = vec!["-n", "6", "--seed", "9", "--duration", "3"];
        flags.extend_from_slice(extra);
        let (r, s) = run_and_sim(&format!("opt{k}"), &flags);
        assert_same_flight(&r, &s);
    }
}

/// Lockstep `swarm run` stays byte-identical to `swarm sim` with the
/// disturbance, the measurement noise and the imperfect network all on
/// (docs/robustness.md): late and lost plans are decided per sender and
/// step, the same way in the agents and in the simulator.
#[test]
fn lockstep_equality_holds_with_every_perturbation_enabled() {
    let everything = [
        "--set",
        "disturbance=gust",
        "--set",
        "disturbance_magnitude=0.05",
        "--set",
        "gust_mean_s=0.5",
        "--set",
        "noise=gaussian",
        "--set",
        "noise_magnitude=0.01",
    ];
    // A fixed sphere in agent 2's way (it starts at (0, 0, 1), n = 6, seed
    // 4: the constraint binds within the 3 s, and the disturbance and the
    // noise push it into the infeasible fallback) and one crossing the swarm.
    let base = scratch("obstacles-cfg");
    let obstacles = base.join("obstacles.toml");
    std::fs::write(
        &obstacles,
        "[[obstacle]]\ncentre = [0.0, -0.1, 1.5]\nradius = 0.2\n\n\
         [[obstacle]]\ncentre = [-3.5, 0.5, -0.5]\nradius = 0.4\nvelocity = [0.6, 0.0, 0.0]\n",
    )
    .expect("obstacle config");
    let obstacles = obstacles.to_string_lossy().into_owned();
    let options: [&[&str]; 4] = [
        &["--set", "plan_delay_steps=2", "--set", "plan_loss=0.3"],
        &[
            "--config",
            &obstacles,
            "--set",
            "plan_delay_steps=1",
            "--set",
            "plan_loss=0.2",
        ],
        &[
            "--set",
            "plan_loss=0.4",
            "--set",
            "missing_plan=hold",
            "--set",
            "lower_index=shifted-plan",
        ],
        &["--set", "plan_delay_steps=4", "--set", "network_seed=5"],
    ];
    for (k, extra) in options.iter().enumerate() {
        let mut flags = vec!["-n", "6", "--seed", "4", "--duration", "3"];
        flags.extend_from_slice(&everything);
        flags.extend_from_slice(extra);
        let (r, s) = run_and_sim(&format!("net{k}"), &flags);
        assert_same_flight(&r, &s);
        if k == 1 {
            // The obstacle was pressed against, not merely carried along.
            let sum = summary(&s);
            assert!(f(&sum, "min_obstacle_clearance_m") < 0.23, "{sum}");
            assert!(sum["infeasible_solves"].as_u64() > Some(0), "{sum}");
        }
    }
}

#[test]
fn realtime_run_completes_and_reports_deadline_misses() {
    let base = scratch("realtime");
    let out = base.join("rt");
    let o = out.to_string_lossy().into_owned();
    let id = run_id("rt");
    swarm_ok(&[
        "run",
        "--run-id",
        &id,
        "-n",
        "10",
        "--seed",
        "1",
        "--duration",
        "3",
        "--clock",
        "realtime",
        "--out",
        &o,
        "--no-plots",
        "--quiet",
    ]);
    let s = summary(&out);
    assert_eq!(s["clock"].as_str(), Some("realtime"));
    assert_eq!(s["steps"].as_u64(), Some(300));
    // Every agent-step is an on-time plan (a solve, its time recorded), a
    // deadline miss, or a step of a failed agent (neither): the counts
    // must agree with the trajectory, whatever the machine's load.
    let misses = s["deadline_misses"].as_u64().expect("deadline_misses") as usize;
    let solves = s["solves"].as_u64().expect("solves") as usize;
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    let timed = traj.solve_times.iter().filter(|t| t.is_finite()).count();
    assert_eq!(timed, solves, "solves vs the trajectory's solve times");
    let untimed = traj.solve_times.len() - timed;
    assert!(
        untimed >= misses,
        "{misses} misses but {untimed} steps without a plan"
    );
    assert_eq!(traj.solve_times.len(), 300 * 10);
    if s["faults"].as_array().is_some_and(|f| f.is_empty()) {
        assert_eq!(
            untimed, misses,
            "no agent failed, so every step without a plan is a miss"
        );
    }
    assert!(
        f(&s, "wall_time_s") >= 2.9,
        "a realtime run of 3 s took {} s",
        f(&s, "wall_time_s")
    );
}

#[test]
fn ctrl_c_stops_every_process_and_a_new_run_works() {
    signal_stops_every_process_and_a_new_run_works(libc::SIGINT, "int");
}

#[test]
fn sigterm_stops_every_process_and_a_new_run_works() {
    // Before the launcher handled SIGTERM it died at once, its processes
    // went down by their parent-death signal, and the run's iceoryx2
    // namespace was left behind.
    signal_stops_every_process_and_a_new_run_works(libc::SIGTERM, "term");
}

/// `sig` to the launcher mid-run: every process it started is gone within
/// 2 s, exit status 1 saying why, no partial output, none of the run's
/// shared memory left, and a new run right after works.
fn signal_stops_every_process_and_a_new_run_works(sig: libc::c_int, tag: &str) {
    let base = scratch(&format!("sig{tag}"));
    let out = base.join("long");
    let id = run_id(tag);
    let mut child = Command::new(swarm_bin())
        .args([
            "run",
            "--run-id",
            &id,
            "-n",
            "6",
            "--duration",
            "600",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start swarm run");
    let launcher = child.id();
    let t = Instant::now();
    let mut kids = Vec::new();
    while t.elapsed() < Duration::from_secs(20) {
        kids = children_of(launcher);
        if kids.len() == 7
            && out
                .with_file_name("long.partial")
                .join("metrics.csv")
                .exists()
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(
        kids.len(),
        7,
        "expected a coordinator and 6 agents, saw {kids:?}"
    );
    // The agents run under SCHED_BATCH (`--agent-scheduling`, default
    // batch), the coordinator under the launcher's own policy.
    for &k in &kids {
        let comm = std::fs::read_to_string(format!("/proc/{k}/comm")).unwrap_or_default();
        // SAFETY: querying the policy of a process this test started.
        let policy = unsafe { libc::sched_getscheduler(k as libc::pid_t) };
        // (comm is the name cut to 15 bytes.)
        match comm.trim() {
            "swarm-agent" => assert_eq!(policy, libc::SCHED_BATCH, "agent {k}"),
            "swarm-coordinat" => assert_eq!(policy, libc::SCHED_OTHER, "coordinator {k}"),
            other => panic!("unexpected child {k} ({other})"),
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: a signal to the launcher this test started.
    unsafe { libc::kill(launcher as i32, sig) };
    let sent = Instant::now();
    let status = child.wait().expect("wait launcher");
    let gone_by = Instant::now();
    while kids.iter().any(|&k| alive(k)) && sent.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        kids.iter().all(|&k| !alive(k)),
        "processes survived signal {sig}: {:?}",
        kids.iter().filter(|&&k| alive(k)).collect::<Vec<_>>()
    );
    assert!(
        gone_by.duration_since(sent) < contract_bound(Duration::from_secs(2)),
        "launcher took {:?}",
        gone_by.duration_since(sent)
    );
    assert_eq!(
        status.code(),
        Some(1),
        "exit status after signal {sig}: {status:?}"
    );
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    assert!(
        err.contains("interrupted"),
        "stderr does not say why: {err}"
    );
    assert!(
        !out.exists() && !out.with_file_name("long.partial").exists(),
        "partial output left behind"
    );
    let ns = swarm_ipc::RunNamespace::with_base(&id, swarm_ipc::namespace::FAST_ROOT_BASE)
        .expect("namespace of the run id");
    assert!(
        !ns.root_path().exists(),
        "namespace directory {} left behind",
        ns.root_path().display()
    );
    let prefix = ns.prefix();
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|f| f.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "shared memory of the run left: {left:?}");
    // A new run right after works.
    let again = base.join("again");
    let a = again.to_string_lossy().into_owned();
    let id2 = run_id("again");
    swarm_ok(&[
        "run",
        "--run-id",
        &id2,
        "-n",
        "6",
        "--duration",
        "1",
        "--out",
        &a,
        "--no-plots",
        "--quiet",
    ]);
    assert!(again.join("summary.json").is_file());
}

/// `--agent-scheduling fifo`: where this user may use SCHED_FIFO, the live
/// coordinator runs at `COORDINATOR_PRIORITY` (at the bottom only while it
/// collects a lockstep step), every agent under SCHED_FIFO
/// below it, members above the agents waiting for them (some agent above
/// the minimum in a packed swarm), and a lockstep run stays bit-identical
/// to `swarm sim`; where it may not, the run is refused up front with an
/// error naming the flag, and nothing is started or written.
#[test]
fn fifo_priorities_follow_the_graph_or_fifo_is_refused_clearly() {
    let base = scratch("fifo");
    let out = base.join("f");
    let o = out.to_string_lossy().into_owned();
    let id = run_id("fifo");
    // A tight start (0.5 m grid, r_cl 0.9 m): agents wait for each other.
    let args = [
        "run",
        "--run-id",
        &id,
        "-n",
        "6",
        "--seed",
        "2",
        "--duration",
        "4",
        "--clock",
        "realtime",
        "--set",
        "init_pitch=0.5",
        "--set",
        "init_half_width=1.0",
        "--agent-scheduling",
        "fifo",
        "--no-plots",
        "--quiet",
        "--out",
        &o,
    ];
    if let Err(e) = swarm_sched::fifo_permitted() {
        let r = swarm(&args);
        assert!(!r.status.success(), "fifo ran without permission ({e})");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            err.contains("--agent-scheduling fifo") && err.contains("SCHED_FIFO"),
            "the error does not name the flag: {err}"
        );
        assert!(!out.exists(), "output written for a refused run");
        return;
    }
    let mut child = Command::new(swarm_bin())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start swarm run");
    let launcher = child.id();
    let t = Instant::now();
    let mut seen_above_min = false;
    let mut seen_all = false;
    let mut seen_top = false;
    while t.elapsed() < Duration::from_secs(20) && !(seen_above_min && seen_all && seen_top) {
        let kids = children_of(launcher);
        let mut agents = 0;
        for &k in &kids {
            let comm = std::fs::read_to_string(format!("/proc/{k}/comm")).unwrap_or_default();
            let Ok((policy, prio)) = swarm_sched::policy_of(k as i32) else {
                continue; // gone meanwhile
            };
            match comm.trim() {
                // At the top, or at the bottom while it collects a lockstep
                // step (step 0 of a realtime run is one).
                "swarm-coordinat" => {
                    assert_eq!(policy, libc::SCHED_FIFO, "coordinator {k}");
                    assert!(
                        [
                            swarm_sched::COORDINATOR_PRIORITY,
                            swarm_sched::AGENT_PRIORITY_MIN
                        ]
                        .contains(&prio),
                        "coordinator at priority {prio}"
                    );
                    seen_top |= prio == swarm_sched::COORDINATOR_PRIORITY;
                }
                "swarm-agent" if policy == libc::SCHED_FIFO => {
                    agents += 1;
                    assert!(
                        (swarm_sched::AGENT_PRIORITY_MIN..=swarm_sched::AGENT_PRIORITY_MAX)
                            .contains(&prio),
                        "agent {k} at priority {prio}"
                    );
                    seen_above_min |= prio > swarm_sched::AGENT_PRIORITY_MIN;
                }
                // An agent not yet switched (it is starting).
                "swarm-agent" => assert!(
                    t.elapsed() < Duration::from_secs(5),
                    "agent {k} policy {policy}"
                ),
                _ => {}
            }
        }
        seen_all |= agents == 6;
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = child.wait().expect("wait launcher");
    assert!(status.success(), "fifo run failed: {status:?}");
    assert!(seen_all, "never saw all six agents under SCHED_FIFO");
    assert!(seen_above_min, "no agent was ever raised above the minimum");
    assert!(seen_top, "the coordinator was never above the agents");
    assert!(summary(&out)["deadline_misses"].as_u64().is_some());
    // Lockstep under fifo: still the simulator's trajectory, bit for bit.
    let (r, s) = run_and_sim_with(
        "fifoeq",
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
        &["--agent-scheduling", "fifo"],
    );
    assert_same_flight(&r, &s);
}

#[test]
fn manual_agent_end_to_end() {
    let base = scratch("manual");
    let out = base.join("m");
    let id = run_id("man");
    let mut child = Command::new(swarm_bin())
        .args([
            "run",
            "--run-id",
            &id,
            "-n",
            "4",
            "--seed",
            "5",
            "--duration",
            "2",
            "--manual-agent",
            "2",
            "--no-plots",
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start swarm run");
    let (cmdline, _launcher_stdout) = manual_agent_command(&mut child, 2);
    let parts: Vec<&str> = cmdline.split_whitespace().collect();
    assert!(parts[0].ends_with("swarm-agent"), "{cmdline}");
    let mut agent = Command::new(parts[0])
        .args(&parts[1..])
        .spawn()
        .expect("start the printed command");
    let st = child.wait().expect("launcher");
    let ast = agent.wait().expect("manual agent");
    assert!(st.success(), "launcher: {st:?}");
    assert!(ast.success(), "manual agent: {ast:?}");
    // And the run is the same as the simulator's.
    let sim = base.join("sim");
    let s = sim.to_string_lossy().into_owned();
    swarm_ok(&[
        "sim",
        "-n",
        "4",
        "--seed",
        "5",
        "--duration",
        "2",
        "--out",
        &s,
        "--no-plots",
        "--quiet",
    ]);
    assert_same_flight(&out, &sim);
}

#[test]
fn two_concurrent_runs_both_complete_correctly() {
    let base = scratch("concurrent");
    let mut procs = Vec::new();
    for k in 0..2 {
        let out = base.join(format!("c{k}"));
        let id = run_id(&format!("c{k}"));
        let p = Command::new(swarm_bin())
            .args([
                "run",
                "--run-id",
                &id,
                "-n",
                "5",
                "--seed",
                &(k + 1).to_string(),
                "--duration",
                "3",
                "--no-plots",
                "--quiet",
                "--out",
            ])
            .arg(&out)
            .spawn()
            .expect("start");
        procs.push((k, out, p));
    }
    for (k, out, mut p) in procs {
        assert!(p.wait().expect("wait").success());
        let sim = base.join(format!("s{k}"));
        let s = sim.to_string_lossy().into_owned();
        swarm_ok(&[
            "sim",
            "-n",
            "5",
            "--seed",
            &(k + 1).to_string(),
            "--duration",
            "3",
            "--out",
            &s,
            "--no-plots",
            "--quiet",
        ]);
        assert_same_flight(&out, &sim);
    }
}

#[test]
fn dumped_problem_from_an_agent_resolves_to_its_plan() {
    let base = scratch("rundump");
    let out = base.join("d");
    let o = out.to_string_lossy().into_owned();
    let id = run_id("dump");
    swarm_ok(&[
        "run",
        "--run-id",
        &id,
        "-n",
        "6",
        "--seed",
        "2",
        "--duration",
        "1",
        "--dump-agent",
        "4",
        "--dump-step",
        "30",
        "--out",
        &o,
        "--no-plots",
        "--quiet",
    ]);
    let file = out.join("problem-agent4-step30.json");
    assert!(file.is_file(), "no dump written");
    let fs = file.to_string_lossy().into_owned();
    let v: serde_json::Value = serde_json::from_str(&swarm_ok(&["solve", &fs])).expect("JSON");
    assert_eq!(v["matches_applied"], serde_json::Value::Bool(true));
    let traj = swarm_output::Trajectory::read(&out.join("trajectory.bin")).expect("trajectory");
    let applied = traj.modes[30 * 6 + 4];
    assert_eq!(
        v["plan"]["modes"][0].as_u64(),
        Some(applied as u64),
        "re-solved first mode differs from the applied one"
    );
}

/// Issue 16, item 4: every launcher flag is validated up front: a timeout
/// of NaN, infinity, 1e30, -1 or 0 s once panicked the coordinator, failed
/// in its own parser with exit 1, or "succeeded" with 0 solves. Now: exit
/// 2 naming the value, nothing started, nothing written. Also a key given
/// by `--set` and its own flag (`--set seed=4 --seed 5`, like `--set
/// agents=0 -n 5`) and an empty `--set` key.
#[test]
fn bad_launcher_flags_exit_2_naming_the_value_and_start_nothing() {
    let base = scratch("bad-flags");
    let out = base.join("r");
    let outs = out.to_string_lossy().into_owned();
    let cases: &[(&[&str], &str)] = &[
        (&["--agent-timeout-s", "nan"], "'nan'"),
        (&["--agent-timeout-s", "inf"], "'inf'"),
        (&["--agent-timeout-s", "1e30"], "'1e30'"),
        (&["--agent-timeout-s=-1"], "'-1'"),
        (&["--agent-timeout-s", "0"], "'0'"),
        (&["--agent-timeout-s", "soon"], "'soon'"),
        (&["--process-log-level", "lo=ud=er"], "lo=ud=er"),
        (&["--set", "seed=4", "--seed", "5"], "--seed 5"),
        (
            &["--set", "clock=realtime", "--clock", "lockstep"],
            "--clock lockstep",
        ),
        (&["--set", "=1"], "key before '=' is empty"),
    ];
    for (extra, needle) in cases {
        let id = run_id("bad");
        let mut args = vec![
            "run",
            "--run-id",
            &id,
            "-n",
            "3",
            "--duration",
            "1",
            "--out",
            &outs,
            "--no-plots",
        ];
        args.extend_from_slice(extra);
        let o = swarm(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{extra:?}: {:?}, stderr {err}",
            o.status
        );
        assert!(
            err.contains(needle),
            "{extra:?}: does not name {needle}: {err}"
        );
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?}: output written");
        assert!(
            !base.join("r.partial").exists(),
            "{extra:?}: partial output"
        );
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// Issue 16, item 1: the run's private directory is created exclusively
/// and never through a symbolic link. A `swarm-RUN_ID/` planted in the
/// temporary directory with a symbolic link named `iceoryx2.toml` (the
/// run once wrote through it into the victim) and a file of the user's
/// (the run once deleted it), and a `swarm-RUN_ID2` that is a symbolic
/// link to another directory (the run once wrote its files there): none
/// is written to or deleted; each run uses a fresh directory of its own
/// and removes exactly that.
#[test]
fn a_planted_private_directory_is_never_followed_nor_deleted() {
    use std::os::unix::fs::PermissionsExt;
    let base = scratch("planted");
    let tmp = base.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let victim = base.join("victim.txt");
    std::fs::write(&victim, "precious\n").unwrap();
    let id = run_id("pl");
    let planted = tmp.join(format!("swarm-{id}"));
    std::fs::create_dir(&planted).unwrap();
    std::fs::write(planted.join("mine.txt"), "mine\n").unwrap();
    std::os::unix::fs::symlink(&victim, planted.join("iceoryx2.toml")).unwrap();
    std::os::unix::fs::symlink(&victim, planted.join("config.toml")).unwrap();
    let elsewhere = base.join("elsewhere");
    std::fs::create_dir(&elsewhere).unwrap();
    let id2 = format!("{id}x");
    std::os::unix::fs::symlink(&elsewhere, tmp.join(format!("swarm-{id2}"))).unwrap();
    for (k, rid) in [&id, &id2].into_iter().enumerate() {
        let out = base.join(format!("r{k}"));
        let o = Command::new(swarm_bin())
            .args([
                "run",
                "--run-id",
                rid,
                "-n",
                "3",
                "--duration",
                "1",
                "--no-plots",
            ])
            .arg("--out")
            .arg(&out)
            .env("TMPDIR", &tmp)
            .env_remove("XDG_RUNTIME_DIR")
            .output()
            .expect("swarm run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "run {rid}: {:?}\n{err}", o.status);
        // The observer configuration went into a fresh directory of the run's own.
        let line = err
            .lines()
            .find(|l| l.contains("iceoryx2 config for observers"))
            .unwrap_or_else(|| panic!("no observer config line: {err}"));
        let used = std::path::PathBuf::from(line.rsplit(": ").next().unwrap().trim());
        assert!(used.starts_with(&tmp), "{line}");
        assert!(
            !used.starts_with(&planted) && !used.starts_with(&elsewhere),
            "{line}"
        );
        assert!(!used.exists(), "the run left {}", used.display());
        assert!(out.join("summary.json").is_file());
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious\n");
    assert_eq!(
        std::fs::read_to_string(planted.join("mine.txt")).unwrap(),
        "mine\n"
    );
    assert!(std::fs::symlink_metadata(planted.join("iceoryx2.toml"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read_dir(&elsewhere).unwrap().count(), 0);
    // Nothing of the runs is left in the temporary directory but what was planted.
    let mut left: Vec<String> = std::fs::read_dir(&tmp)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    let mut planted_names = vec![format!("swarm-{id}"), format!("swarm-{id2}")];
    planted_names.sort();
    assert_eq!(left, planted_names);
    let _ = std::fs::set_permissions(&planted, std::fs::Permissions::from_mode(0o700));
    let _ = std::fs::remove_dir_all(&base);
}

/// Issue 16, item 11: a second `swarm run` with the run id of a live run
/// is refused (exit 2) without touching the live run: it once deleted the
/// first run's `/tmp/swarm-ID/` on its way out.
#[test]
fn a_duplicate_run_id_is_refused_and_the_live_run_is_untouched() {
    let base = scratch("dup-id");
    let tmp = base.join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let id = run_id("dup");
    let first = base.join("first");
    let mut child = Command::new(swarm_bin())
        .args([
            "run",
            "--run-id",
            &id,
            "-n",
            "3",
            "--duration",
            "3",
            "--clock",
            "realtime",
            "--no-plots",
        ])
        .arg("--out")
        .arg(&first)
        .env("TMPDIR", &tmp)
        .env_remove("XDG_RUNTIME_DIR")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("first run");
    let partial = base.join("first.partial");
    let t = Instant::now();
    while !partial.join("metrics.csv").is_file() && t.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(partial.is_dir(), "the first run did not start");
    let private: Vec<_> = std::fs::read_dir(&tmp)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(private.len(), 1, "{private:?}");
    let second = base.join("second");
    let o = Command::new(swarm_bin())
        .args([
            "run",
            "--run-id",
            &id,
            "-n",
            "3",
            "--duration",
            "1",
            "--no-plots",
        ])
        .arg("--out")
        .arg(&second)
        .env("TMPDIR", &tmp)
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .expect("second run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(&id) && err.contains("live run"), "{err}");
    assert!(!second.exists());
    assert!(
        private[0].join("config.toml").is_file(),
        "the live run's directory was touched"
    );
    let st = child.wait().expect("first run");
    assert!(st.success(), "{st:?}");
    assert!(first.join("summary.json").is_file());
    assert!(!private[0].exists());
    let _ = std::fs::remove_dir_all(&base);
}

/// Issue 16, item 15: a descriptor limit too small for n agents is refused
/// up front (exit 2, saying what to raise) instead of failing mid-start
/// with "ServiceInCorruptedState" and ~300 KB of iceoryx2 struct dumps.
#[test]
fn too_few_file_descriptors_are_refused_up_front() {
    use std::os::unix::process::CommandExt;
    let base = scratch("fds");
    let out = base.join("r");
    let id = run_id("fd");
    let mut cmd = Command::new(swarm_bin());
    cmd.args([
        "run",
        "--run-id",
        &id,
        "-n",
        "10",
        "--duration",
        "1",
        "--no-plots",
    ])
    .arg("--out")
    .arg(&out);
    // SAFETY: setrlimit is async-signal-safe; it only lowers this child's limit.
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 64,
                rlim_max: 64,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let o = cmd.output().expect("swarm run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("ulimit -n") && err.contains("10 agents"),
        "{err}"
    );
    assert!(err.len() < 2000, "{} bytes of messages", err.len());
    assert!(!out.exists() && !base.join("r.partial").exists());
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn run_ids_differ_from_call_to_call() {
    // Two tests once called run_id("again") and could share a namespace.
    let ids: std::collections::BTreeSet<String> = (0..100).map(|_| run_id("again")).collect();
    assert_eq!(ids.len(), 100);
}

/// The README's main job (`swarm run`, every default: 20 UAVs, 100 s, 21
/// processes in lockstep) ends where the committed Table II run
/// `results/table2/runs/dsmpc-seed1/` ends, byte for byte.
#[test]
fn the_main_job_reproduces_the_committed_final_state() {
    let committed =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/table2/runs/dsmpc-seed1");
    let base = scratch("main-job");
    let out = base.join("run");
    let o = out.to_string_lossy().into_owned();
    let id = run_id("main");
    swarm_ok(&["run", "--run-id", &id, "--out", &o, "--no-plots", "--quiet"]);
    let read = |p: std::path::PathBuf| {
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    // The same configuration first: if the defaults change, the committed
    // results must be made again (results/table2/table2.md says how).
    assert_eq!(
        read(out.join("config.toml")),
        read(committed.join("config.toml")),
        "the default configuration differs from the committed run's"
    );
    assert_eq!(
        read(out.join("final_state.csv")),
        read(committed.join("final_state.csv")),
        "the main job's final state differs from the committed one"
    );
}

/// `swarm bench realtime --keep` leaves each run's directory, numbered, with
/// the miss report a user reads (`docs/debugging.md`); without it they are
/// removed.
#[test]
fn bench_realtime_keep_leaves_every_run_with_its_miss_report() {
    let base = scratch("bench-kept");
    let out = swarm(&[
        "bench",
        "realtime",
        "--sizes",
        "2",
        "--duration",
        "0.5",
        "--repeats",
        "2",
        "--keep",
        "--out",
        base.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    for k in 1..=2 {
        let run = base.join(format!("run-iceoryx2-n2-{k}"));
        for f in ["misses.csv", "summary.json", "metrics.csv"] {
            assert!(run.join(f).is_file(), "{} has no {f}", run.display());
        }
    }
    let plain = base.join("plain");
    let out = swarm(&[
        "bench",
        "realtime",
        "--sizes",
        "2",
        "--duration",
        "0.5",
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let left: Vec<_> = std::fs::read_dir(&plain)
        .map(|d| d.filter_map(Result::ok).map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "left behind: {left:?}");
    let _ = std::fs::remove_dir_all(&base);
}

/// `swarm bench` never deletes a directory it did not create: `--out`
/// given a user's directory (soak), or one holding a directory of a
/// run's name that is not a run's (realtime), keeps the user's files; the
/// run refuses instead. (Both used to be removed whole before the run.)
#[test]
fn bench_never_deletes_a_directory_it_did_not_create() {
    let base = scratch("bench-keep");
    let mine = base.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "keep me").unwrap();
    let out = swarm(&[
        "bench",
        "soak",
        "-n",
        "2",
        "--duration",
        "20",
        "--out",
        mine.to_str().unwrap(),
    ]);
    assert!(!out.status.success(), "soak into a user's directory ran");
    assert_eq!(
        std::fs::read_to_string(mine.join("notes.txt")).unwrap(),
        "keep me"
    );
    let scratch_dir = base.join("scratch");
    // The bench names its runs `run-TRANSPORT-nN`.
    let named = scratch_dir.join("run-iceoryx2-n2");
    std::fs::create_dir_all(&named).unwrap();
    std::fs::write(named.join("notes.txt"), "keep me too").unwrap();
    let out = swarm(&[
        "bench",
        "realtime",
        "--sizes",
        "2",
        "--duration",
        "1",
        "--out",
        scratch_dir.to_str().unwrap(),
    ]);
    assert!(
        !out.status.success(),
        "the bench ran over a user's directory"
    );
    assert_eq!(
        std::fs::read_to_string(named.join("notes.txt")).unwrap(),
        "keep me too"
    );
}
