//! Synthetic run directories for the tests of swarm-view.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use swarm_output::{Fault, Summary, Trajectory, METRICS_HEADER};

pub const DBAR: f64 = 0.7875;
pub const DT: f64 = 0.01;

/// A fresh directory `target/tmp/swarm-view/<test>/`.
pub fn out_dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("swarm-view")
        .join(test);
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// The summary of a synthetic run. Built from JSON rather than as a struct
/// literal, so that a field `swarm_output::Summary` gains with a serde
/// default (an `Option`) needs no change here.
pub fn summary(n: usize, steps: usize, faults: Vec<Fault>) -> Summary {
    serde_json::from_value(serde_json::json!({
        "n_agents": n,
        "seed": 7,
        "strategy": "dsmpc",
        "policy": "full",
        "solver": "fast",
        "clock": "lockstep",
        "steps": steps as u64,
        "duration_s": steps as f64 * DT,
        "mu_a": 1.0,
        "mu_p": 0.4,
        "mu_p_opt": 0.52,
        "mu_p_opt_source": "published",
        "mu_delta": 0.2,
        "mu_p_time_mean": 0.3,
        "mu_delta_time_mean": 0.4,
        "time_to_aggregate_s": steps as f64 * DT * 0.6,
        "cost_j": 10.0,
        "solve_time_mean_s": 1e-4,
        "solve_time_p50_s": 1e-4,
        "solve_time_p99_s": 2e-4,
        "solve_time_max_s": 3e-4,
        "solves": steps * n,
        "min_distance_m": 0.6,
        "collisions": 0,
        "infeasible_solves": 0,
        "deadline_misses": 0,
        "faults": faults,
        "rejected_messages": BTreeMap::<String, u64>::new(),
        "wall_time_s": 1.0,
        "wall_time_per_step_s": 1e-3,
        "config": {"agents": n, "dbar": DBAR, "dlow": 0.45, "dt": DT},
    }))
    .expect("a complete summary")
}

/// Write a run directory whose agent i is at `pos(k, i)` at step k.
pub fn write_run(
    dir: &Path,
    n: usize,
    steps: usize,
    faults: Vec<Fault>,
    pos: impl Fn(usize, usize) -> [f64; 3],
) {
    fs::create_dir_all(dir).unwrap();
    let states = (0..=steps)
        .flat_map(|k| (0..n).map(move |i| (k, i)))
        .map(|(k, i)| {
            let p = pos(k, i);
            [p[0], p[1], p[2], 0.0, 0.0, 0.0]
        })
        .collect();
    Trajectory {
        n_agents: n,
        dt: DT,
        states,
        modes: vec![1; steps * n],
        solve_times: vec![1e-4; steps * n],
    }
    .write(&dir.join("trajectory.bin"))
    .unwrap();
    let mut m = fs::File::create(dir.join("metrics.csv")).unwrap();
    writeln!(m, "{METRICS_HEADER}").unwrap();
    for k in 0..=steps {
        let tau = k as f64 / steps as f64;
        let mu_a = (0.25 + 0.75 * tau * 1.6).min(1.0);
        let mu_p = 0.05 + 0.35 * tau;
        let solve = if k == 0 { "" } else { "1e-4" };
        writeln!(
            m,
            "{k},{},{mu_a},{mu_p},1.0,0.6,{solve},{solve}",
            k as f64 * DT
        )
        .unwrap();
    }
    fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&summary(n, steps, faults)).unwrap(),
    )
    .unwrap();
    fs::write(dir.join("config.toml"), format!("agents = {n}\n")).unwrap();
}

/// n agents on a horizontal ring that turns and shrinks from radius 4 m at
/// z = 0 to radius 2.2 m at z = 1.5 m: well apart at every frame, every
/// agent moving.
pub fn ring(n: usize, steps: usize) -> impl Fn(usize, usize) -> [f64; 3] {
    move |k, i| {
        let tau = k as f64 / steps as f64;
        let r = 4.0 - 1.8 * tau;
        let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64 + 0.6 * tau;
        [r * a.cos(), r * a.sin(), 1.5 * tau]
    }
}

/// n agents on a grid of pitch 1.2 m contracting to pitch 0.8 m (> dbar).
pub fn grid(n: usize, steps: usize) -> impl Fn(usize, usize) -> [f64; 3] {
    let side = (n as f64).cbrt().ceil() as usize;
    move |k, i| {
        let tau = k as f64 / steps as f64;
        let pitch = 1.2 - 0.4 * tau;
        let (a, b, c) = (i % side, (i / side) % side, i / (side * side));
        let h = (side as f64 - 1.0) / 2.0;
        [
            (a as f64 - h) * pitch,
            (b as f64 - h) * pitch,
            (c as f64 - h) * pitch,
        ]
    }
}

/// Every file name in `dir`, sorted.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}
