//! `swarm sim` end to end: the paper's properties on real runs, the output
//! contract, invalid input, the fast solver against the reference solver,
//! and problem dumps re-solved by `swarm solve`.

mod common;
use common::*;

const DLOW: f64 = 0.45;

fn fly(strategy: &str, seed: u64, n: usize, duration: &str, extra: &[&str]) -> serde_json::Value {
    let out = scratch(&format!("sim-{strategy}-{seed}"));
    let dir = out.join("run");
    let seed_s = seed.to_string();
    let n_s = n.to_string();
    let mut args = vec![
        "sim",
        "--strategy",
        strategy,
        "--seed",
        &seed_s,
        "-n",
        &n_s,
        "--duration",
        duration,
        "--out",
    ];
    let d = dir.to_string_lossy().into_owned();
    args.push(&d);
    args.extend_from_slice(&["--no-plots", "--quiet"]);
    args.extend_from_slice(extra);
    swarm_ok(&args);
    for file in [
        "summary.json",
        "metrics.csv",
        "final_state.csv",
        "trajectory.bin",
        "config.toml",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let s = summary(&dir);
    let _ = std::fs::remove_dir_all(&out);
    s
}

fn assert_aggregated_safely(s: &serde_json::Value) {
    assert_eq!(f(s, "mu_a"), 1.0, "not aggregated: {s}");
    assert!(
        f(s, "min_distance_m") > DLOW,
        "min distance {} <= dlow",
        f(s, "min_distance_m")
    );
    assert_eq!(s["collisions"].as_u64(), Some(0));
}

#[test]
fn dsmpc_n20_paper_protocol_aggregates_without_collisions() {
    for seed in 1..=5 {
        let s = fly("dsmpc", seed, 20, "100", &[]);
        assert_aggregated_safely(&s);
        assert_eq!(s["steps"].as_u64(), Some(10_000));
        assert_eq!(s["mu_p_opt"].as_f64(), Some(0.477));
    }
}

#[test]
fn dclf_n20_paper_protocol_aggregates_without_collisions() {
    for seed in 1..=5 {
        let s = fly("dclf", seed, 20, "100", &[]);
        assert_aggregated_safely(&s);
    }
}

#[test]
fn csmpc_small_swarm_aggregates_without_collisions() {
    // A 3x3x3 start grid so that six agents can gather in a short run.
    let s = fly("csmpc", 3, 6, "30", &["--set", "init_half_width=1"]);
    assert_aggregated_safely(&s);
    assert!(f(&s, "solve_time_mean_s") > 0.0);
}

#[test]
fn summary_has_every_contract_key() {
    let s = fly("dsmpc", 7, 4, "0.5", &[]);
    for key in [
        "n_agents",
        "seed",
        "strategy",
        "policy",
        "clock",
        "steps",
        "duration_s",
        "mu_a",
        "mu_p",
        "mu_p_opt",
        "mu_p_opt_source",
        "mu_delta",
        "mu_p_time_mean",
        "mu_delta_time_mean",
        "cost_j",
        "solve_time_mean_s",
        "solve_time_p50_s",
        "solve_time_p99_s",
        "solve_time_max_s",
        "min_distance_m",
        "collisions",
        "infeasible_solves",
        "deadline_misses",
        "wall_time_s",
        "config",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(s["config"]["agents"].as_u64(), Some(4));
    assert!(s["mu_p_opt_source"]
        .as_str()
        .unwrap_or("")
        .starts_with("published"));
}

/// Each earlier default far field still flies its committed runs exactly:
/// `far_field_norm = none` (w = 1, every result before the normalised
/// rules), `far_field_norm = radial` (Table II and the scaling study
/// until `saturated` became the default), `saturated` (until `shell`) and
/// `shell` (until `shell-floor`). The fixtures are
/// `results/table2/runs/dsmpc-seed1/final_state.csv` as committed with each
/// (n = 20, seed 1, 100 s).
#[test]
fn earlier_default_far_fields_reproduce_their_runs_byte_for_byte() {
    let base = scratch("far-earlier");
    // The rules that were the default before `shell-floor`, each at the
    // constant it flew with (`none` ignores it).
    for (norm, gain, fixture) in [
        (
            "none",
            "0.35",
            "dsmpc-n20-seed1-far-unnormalised.final_state.csv",
        ),
        (
            "radial",
            "0.35",
            "dsmpc-n20-seed1-far-radial.final_state.csv",
        ),
        (
            "saturated",
            "0.35",
            "dsmpc-n20-seed1-far-saturated.final_state.csv",
        ),
        ("shell", "0.12", "dsmpc-n20-seed1-far-shell.final_state.csv"),
    ] {
        let dir = base.join(norm);
        let d = dir.to_string_lossy().into_owned();
        let set = format!("far_field_norm={norm}");
        swarm_ok(&[
            "sim",
            "-n",
            "20",
            "--seed",
            "1",
            "--duration",
            "100",
            "--set",
            &set,
            "--set",
            &format!("far_field_gain={gain}"),
            "--out",
            &d,
            "--no-plots",
            "--quiet",
        ]);
        let got = std::fs::read(dir.join("final_state.csv")).expect("final_state.csv");
        let want = std::fs::read(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../tests/data")
                .join(fixture),
        )
        .expect("fixture");
        assert!(
            got == want,
            "far_field_norm = {norm} no longer flies its earlier runs"
        );
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// A disturbance moves the true states (the run differs from the
/// undisturbed one), its keys are written to `config.toml`, and the run
/// reads back from that file as the same run (what `swarm run`'s agents do).
#[test]
fn disturbed_runs_differ_are_reproducible_and_write_their_keys() {
    let base = scratch("disturbed");
    let sim = |name: &str, extra: &[&str]| {
        let dir = base.join(name);
        let d = dir.to_string_lossy().into_owned();
        let mut a = vec![
            "sim",
            "-n",
            "6",
            "--seed",
            "3",
            "--duration",
            "5",
            "--out",
            &d,
            "--no-plots",
            "--quiet",
        ];
        a.extend_from_slice(extra);
        swarm_ok(&a);
        dir
    };
    let plain = sim("plain", &[]);
    let flags = [
        "--set",
        "disturbance=gust",
        "--set",
        "disturbance_magnitude=0.05",
        "--set",
        "noise=gaussian",
        "--set",
        "noise_magnitude=0.01",
    ];
    let disturbed = sim("disturbed", &flags);
    let read = |d: &std::path::Path| std::fs::read(d.join("final_state.csv")).expect("final");
    assert!(
        read(&plain) != read(&disturbed),
        "the disturbance did nothing"
    );
    let toml = std::fs::read_to_string(disturbed.join("config.toml")).expect("config.toml");
    assert!(
        toml.contains("disturbance = \"gust\"") && toml.contains("noise_magnitude = 0.01"),
        "{toml}"
    );
    let plain_toml = std::fs::read_to_string(plain.join("config.toml")).expect("config.toml");
    assert!(!plain_toml.contains("disturbance"), "{plain_toml}");
    let cfg = disturbed.join("config.toml").to_string_lossy().into_owned();
    let again = sim("again", &["--config", &cfg]);
    assert!(read(&again) == read(&disturbed), "not reproducible");
    let s = summary(&disturbed);
    assert_eq!(s["collisions"].as_u64(), Some(0));
    let _ = std::fs::remove_dir_all(&base);
}

/// A config file with `[[obstacle]]` entries (and any other lines).
fn obstacle_config(dir: &std::path::Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write config");
    p.to_string_lossy().into_owned()
}

/// A fixed sphere at the start barycentre: the swarm aggregates around it
/// (mu_a = 1) without touching it or each other, and the summary reports
/// the obstacle metrics.
#[test]
fn a_swarm_aggregates_around_a_fixed_obstacle_at_its_barycentre() {
    let base = scratch("obstacle-fixed");
    // n = 20, seed 1: the start barycentre is within a grid cell of the
    // origin; a sphere between the grid points clears every start point.
    let cfg = obstacle_config(
        &base,
        "fixed.toml",
        "[[obstacle]]\ncentre = [0.5, 0.5, 0.5]\nradius = 0.5\n",
    );
    for strategy in ["dsmpc", "dclf"] {
        let s = fly(strategy, 1, 20, "100", &["--config", &cfg]);
        assert_aggregated_safely(&s);
        assert_eq!(s["obstacle_collisions"].as_u64(), Some(0), "{strategy}");
        let c = f(&s, "min_obstacle_clearance_m");
        assert!(c > 0.225 && c < 1.0, "{strategy}: clearance {c}");
    }
    let plain = fly("dsmpc", 1, 20, "5", &[]);
    assert!(plain.get("obstacle_collisions").is_none(), "{plain}");
    let _ = std::fs::remove_dir_all(&base);
}

/// The default far field packs a swarm of 50 close to the best known packing
/// (the unnormalised far field ended 77% too dense at this size, the
/// `spread` rule up to 15%), without pressing neighbours together: the median
/// nearest neighbour stays at 0.85 dbar or more (`spread` left it at 0.83).
#[test]
fn default_far_field_packs_a_swarm_of_fifty() {
    for seed in [1, 2] {
        let s = fly("dsmpc", seed, 50, "100", &[]);
        assert_aggregated_safely(&s);
        assert_eq!(
            s["config"]["far_field_norm"].as_str(),
            Some(swarm_config::Config::default().far_field_norm.as_str())
        );
        let (mu_p, opt) = (f(&s, "mu_p"), f(&s, "mu_p_opt"));
        assert!(
            (mu_p - opt).abs() <= 0.10 * opt,
            "seed {seed}: mu_p {mu_p} vs mu_p_opt {opt}"
        );
        let nn = f(&s, "nn_distance_median_m") / 0.7875;
        assert!(
            (0.85..=1.1).contains(&nn),
            "seed {seed}: median NN {nn} dbar"
        );
    }
}

#[test]
fn fast_and_exhaustive_solvers_fly_identical_trajectories() {
    let base = scratch("solvers");
    let mut finals = Vec::new();
    let mut trajs = Vec::new();
    for solver in ["fast", "exhaustive"] {
        let dir = base.join(solver);
        let d = dir.to_string_lossy().into_owned();
        swarm_ok(&[
            "sim",
            "-n",
            "10",
            "--seed",
            "4",
            "--duration",
            "3",
            "--solver",
            solver,
            "--out",
            &d,
            "--no-plots",
            "--quiet",
        ]);
        finals.push(std::fs::read(dir.join("final_state.csv")).expect("final_state.csv"));
        trajs.push(
            swarm_output::Trajectory::read(&dir.join("trajectory.bin")).expect("trajectory.bin"),
        );
    }
    assert!(
        finals[0] == finals[1],
        "final_state.csv differs between solvers"
    );
    assert_eq!(trajs[0].states, trajs[1].states);
    assert_eq!(trajs[0].modes, trajs[1].modes);
    assert!(
        trajs[0].modes.iter().any(|&m| m != 1),
        "nobody moved: the comparison proves nothing"
    );
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn dumped_problem_resolves_to_the_applied_plan() {
    let base = scratch("dump");
    let dir = base.join("run");
    let d = dir.to_string_lossy().into_owned();
    swarm_ok(&[
        "sim",
        "-n",
        "8",
        "--seed",
        "2",
        "--duration",
        "1",
        "--dump-agent",
        "3",
        "--dump-step",
        "40",
        "--out",
        &d,
        "--no-plots",
        "--quiet",
    ]);
    let file = dir.join("problem-agent3-step40.json");
    assert!(file.is_file());
    let f_s = file.to_string_lossy().into_owned();
    for solver in ["fast", "exhaustive"] {
        let out = swarm_ok(&["solve", &f_s, "--solver", solver]);
        let v: serde_json::Value = serde_json::from_str(&out).expect("solve prints JSON");
        assert_eq!(v["matches_applied"], serde_json::Value::Bool(true), "{out}");
        assert_eq!(v["plan"]["modes"], v["applied"]["modes"]);
    }
    // The applied plan's first mode is what the trajectory shows for agent 3 at step 40.
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn invalid_configurations_exit_2_name_the_value_and_write_nothing() {
    let base = scratch("invalid");
    let bad_toml = base.join("bad.toml");
    std::fs::write(&bad_toml, "agents = [3\n").unwrap();
    let unknown_key = base.join("unknown.toml");
    std::fs::write(&unknown_key, "agents = 3\nhorizn = 2\n").unwrap();
    let obstacle = |name: &str, text: &str| -> Vec<String> {
        let p = base.join(name);
        std::fs::write(&p, text).unwrap();
        vec!["--config".into(), p.to_string_lossy().into_owned()]
    };
    let negative = obstacle(
        "neg.toml",
        "[[obstacle]]\ncentre = [0.5, 0.5, 0.5]\nradius = -0.4\n",
    );
    let nan = obstacle(
        "nan.toml",
        "[[obstacle]]\ncentre = [0.5, nan, 0.5]\nradius = 0.4\n",
    );
    // n = 20, seed 1 starts an agent at a grid point; a sphere around the
    // whole grid's centre region covers one of them.
    let inside = obstacle(
        "inside.toml",
        "agents = 20\n[[obstacle]]\ncentre = [0.0, 0.0, 0.0]\nradius = 2.0\n",
    );
    let csmpc = obstacle(
        "csmpc.toml",
        "strategy = \"csmpc\"\n[[obstacle]]\ncentre = [0.5, 0.5, 0.5]\nradius = 0.2\n",
    );
    let cases: Vec<(Vec<String>, &str)> = vec![
        (negative, "-0.4"),
        (nan, "obstacle[0].centre"),
        (inside, "starts at"),
        (csmpc, "cSMPC does not handle obstacles"),
        (vec!["-n".into(), "1".into()], "1"),
        (vec!["--set".into(), "dt=0".into()], "dt"),
        (vec!["--set".into(), "dt=-0.01".into()], "-0.01"),
        (vec!["--set".into(), "horizon=0".into()], "horizon"),
        (vec!["--set".into(), "dlow=0.2".into()], "0.2"),
        (vec!["--set".into(), "dlow=0.787".into()], "0.787"),
        (vec!["--set".into(), "r_cl=0.7".into()], "0.7"),
        (vec!["--strategy".into(), "xmpc".into()], "xmpc"),
        (vec!["--policy".into(), "zigzag".into()], "zigzag"),
        (
            vec!["--config".into(), bad_toml.to_string_lossy().into_owned()],
            "bad.toml",
        ),
        (
            vec![
                "--config".into(),
                unknown_key.to_string_lossy().into_owned(),
            ],
            "horizn",
        ),
        (vec!["--set".into(), "nosuchkey=1".into()], "nosuchkey"),
        (
            vec!["--set".into(), "disturbance_magnitude=-0.5".into()],
            "-0.5",
        ),
        (vec!["--set".into(), "disturbance=storm".into()], "storm"),
        (
            vec!["--set".into(), "noise_magnitude=nan".into()],
            "noise_magnitude",
        ),
    ];
    for (k, (extra, needle)) in cases.iter().enumerate() {
        let out = base.join(format!("out{k}"));
        let mut args: Vec<String> = vec![
            "sim".into(),
            "--out".into(),
            out.to_string_lossy().into_owned(),
            "--quiet".into(),
        ];
        args.extend(extra.iter().cloned());
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = swarm(&argv);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{extra:?}: exit {:?}, stderr {err}",
            o.status
        );
        assert!(
            err.contains(needle),
            "{extra:?}: message does not name {needle}: {err}"
        );
        assert!(!out.exists(), "{extra:?}: output directory was written");
        assert!(!base.join(format!("out{k}.partial")).exists());
    }
    let _ = std::fs::remove_dir_all(&base);
}

#[test]
fn invalid_bench_flags_exit_2_naming_the_value_and_run_nothing() {
    let base = scratch("bench-bad");
    let out = base.join("bench");
    let outs = out.to_string_lossy().into_owned();
    let cases: [(&[&str], &str); 3] = [
        (&["bench", "lockstep", "--repeats", "0"], "--repeats 0"),
        (&["bench", "lockstep", "--sizes", "10,x"], "\"x\""),
        (&["bench", "realtime", "--sizes", "ten"], "\"ten\""),
    ];
    for (argv, needle) in cases {
        let mut args = argv.to_vec();
        args.extend(["--out", &outs]);
        let o = swarm(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{argv:?}: stderr {err}");
        assert!(
            err.contains(needle),
            "{argv:?}: does not name {needle}: {err}"
        );
        assert!(!out.exists(), "{argv:?}: a run was started");
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// Issue 16, item 8: every `--set` is checked. A key also given by its own
/// flag (`--set agents=0 -n 5`: the flag won silently) is refused, naming
/// both; a key `swarm sim` does not use (`clock`: it was silently ignored)
/// runs with a warning that says so.
#[test]
fn sim_refuses_a_key_set_twice_and_warns_that_it_ignores_the_clock() {
    let base = scratch("set-checks");
    let out = base.join("twice");
    let o = swarm(&[
        "sim",
        "--set",
        "agents=0",
        "-n",
        "5",
        "--duration",
        "0.1",
        "--out",
        &out.to_string_lossy(),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("agents=0") && err.contains("--agents 5"),
        "{err}"
    );
    assert!(!out.exists());
    let out = base.join("clock");
    let o = swarm(&[
        "sim",
        "-n",
        "3",
        "--duration",
        "0.1",
        "--set",
        "clock=realtime",
        "--out",
        &out.to_string_lossy(),
        "--no-plots",
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("clock") && err.contains("ignored"),
        "{err}"
    );
    assert!(out.join("summary.json").is_file());
    let _ = std::fs::remove_dir_all(&base);
}

/// Issue 16, item 15: `swarm solve` on a dump with a finite but invalid
/// model value said "model parameter is not finite"; it names the field
/// and the value now.
#[test]
fn solve_names_an_invalid_model_field() {
    let base = scratch("solve-model");
    let dir = base.join("run");
    let d = dir.to_string_lossy().into_owned();
    swarm_ok(&[
        "sim",
        "-n",
        "4",
        "--duration",
        "0.1",
        "--dump-agent",
        "1",
        "--dump-step",
        "3",
        "--out",
        &d,
        "--no-plots",
        "--quiet",
    ]);
    let dump: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.join("problem-agent1-step3.json")).expect("dump"),
    )
    .expect("dump parses");
    for (field, value, needle) in [
        ("dt", serde_json::json!(-0.01), "model.dt = -0.01"),
        ("vbar", serde_json::json!(0.0), "model.vbar = 0"),
    ] {
        let mut bad = dump.clone();
        bad["problem"]["model"][field] = value;
        let f = base.join(format!("bad-{field}.json"));
        std::fs::write(&f, serde_json::to_string(&bad).unwrap()).unwrap();
        let o = swarm(&["solve", &f.to_string_lossy()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{field}: {err}");
        assert!(err.contains(needle), "{field}: {err}");
        assert!(!err.contains("not finite"), "{field}: {err}");
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// `--print-config` prints the resolved configuration and runs nothing; fed
/// back through `--config` it is the same configuration (so the printed
/// file reproduces the run).
#[test]
fn print_config_shows_the_resolved_configuration_and_reads_back() {
    let base = scratch("print-config");
    let out = base.join("never");
    let o = out.to_string_lossy().into_owned();
    let printed = swarm_ok(&[
        "sim",
        "-n",
        "7",
        "--set",
        "far_field_norm=radial-core",
        "--out",
        &o,
        "--print-config",
    ]);
    assert!(!out.exists(), "--print-config ran the simulation");
    assert!(printed.contains("agents = 7"), "{printed}");
    assert!(
        printed.contains("far_field_norm = \"radial-core\""),
        "{printed}"
    );
    let file = base.join("printed.toml");
    std::fs::write(&file, &printed).expect("write the printed configuration");
    let f = file.to_string_lossy().into_owned();
    let again = swarm_ok(&["sim", "--config", &f, "--print-config"]);
    assert_eq!(
        again, printed,
        "the printed configuration does not read back"
    );
    let run = swarm_ok(&[
        "run",
        "--config",
        &f,
        "--clock",
        "realtime",
        "--print-config",
    ]);
    assert!(run.contains("clock = \"realtime\""), "{run}");
    let _ = std::fs::remove_dir_all(&base);
}

/// `tools/packed_structure.py` (the figures of docs/decisions.md, "A
/// saturating pull") reads committed runs: seed 1 at n = 10 has its
/// neighbours at 0.80 dbar and an arrangement below μp_opt at
/// uncompressed contacts; a run of another far-field rule is refused with
/// exit 2 and nothing on standard output.
#[test]
fn packed_structure_tool_reads_the_committed_scaling_runs() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let tool = root.join("tools/packed_structure.py");
    let run = |dir: &str| {
        std::process::Command::new("python3")
            .arg(&tool)
            .arg(root.join(dir))
            .output()
            .expect("python3 runs")
    };
    let out = run("results/scaling-saturated/runs/n10-seed1");
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    let row: Vec<f64> = text
        .lines()
        .nth(1)
        .expect("a row")
        .split(',')
        .skip(1)
        .map(|v| v.parse().expect("a number"))
        .collect();
    let (nn, mu_p, at_dbar, vs_opt) = (row[0], row[1], row[2], row[3]);
    assert!((nn - 0.80).abs() < 0.005, "{text}");
    assert!(at_dbar < mu_p && vs_opt < -0.2, "{text}");
    let refused = run("results/scaling-radial/runs/n10-seed1");
    assert_eq!(refused.status.code(), Some(2), "{refused:?}");
    assert!(refused.stdout.is_empty(), "{refused:?}");
    assert!(String::from_utf8_lossy(&refused.stderr).contains("'radial'"));
}
