//! The commented example files of `configs/` load, validate, and say what
//! their comments say: `paper.toml` is the paper's Table I (and the
//! defaults agree with it), `realtime-150.toml` flies 150 UAVs in real time,
//! `ablation.toml` switches two of the choices the paper leaves open and
//! nothing else.

use std::path::PathBuf;
use swarm_config::{Clock, Config, LowerIndex, Policy, SolveOrder, Strategy};

fn example(name: &str) -> Config {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name);
    let cfg = Config::from_toml_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    cfg.validate()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    cfg
}

#[test]
fn every_file_in_configs_is_tested_here() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("configs/ exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert_eq!(names, ["ablation.toml", "paper.toml", "realtime-150.toml"]);
}

#[test]
fn paper_toml_is_table_one_and_the_defaults() {
    let c = example("paper.toml");
    // Table I of the paper.
    let l = 0.225;
    assert_eq!(c.agents, 20);
    assert_eq!(c.duration_s, 100.0);
    assert_eq!(c.strategy, Strategy::Dsmpc);
    assert_eq!(c.policy, Policy::Full);
    assert_eq!(c.frame_length, l);
    assert_eq!((c.vbar, c.wbar), (0.1, 0.2));
    assert!((c.dbar - 3.5 * l).abs() < 1e-15, "dbar {}", c.dbar);
    assert!((c.dlow - 2.0 * l).abs() < 1e-15, "dlow {}", c.dlow);
    assert!((c.r_cl - 4.0 * l).abs() < 1e-15, "r_cl {}", c.r_cl);
    assert_eq!((c.horizon, c.dt), (3, 0.01));
    assert_eq!(c.phi_max, std::f64::consts::FRAC_PI_6);
    assert_eq!(c.theta_max, std::f64::consts::FRAC_PI_6);
    assert_eq!(c.psi_max, std::f64::consts::PI);
    // The file only restates the defaults.
    assert_eq!(c, Config::default());
}

#[test]
fn realtime_150_is_150_uavs_on_the_realtime_clock() {
    let c = example("realtime-150.toml");
    assert_eq!(c.agents, 150);
    assert_eq!(c.clock, Clock::Realtime);
    let d = Config::default();
    assert_eq!(c.dt, d.dt, "the paper's T");
    assert_eq!(c.horizon, d.horizon);
}

#[test]
fn ablation_toml_changes_two_choices_only() {
    let c = example("ablation.toml");
    assert_eq!(c.lower_index, LowerIndex::ShiftedPlan);
    assert_eq!(c.solve_order, SolveOrder::Ascending);
    let back = Config {
        lower_index: LowerIndex::Hold,
        solve_order: SolveOrder::Descending,
        ..c
    };
    assert_eq!(back, Config::default());
}
