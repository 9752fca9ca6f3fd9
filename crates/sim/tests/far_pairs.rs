//! `far_field_pairs`: with agent weights (`agent`, the default) the pull
//! of i on j is not the pull of j on i, and a packed swarm can travel as a
//! whole; with pair weights (`symmetric`, `product`) every pair pulls both
//! ways alike and the packed swarm stays where it is (`docs/decisions.md`,
//! "A packed swarm that travels"). The drift is `summary.json`'s
//! `barycentre_drift_m`.

use swarm_config::{Config, FarFieldPairs};
use swarm_sim::{run, SimOptions, Simulation};

fn config(pairs: FarFieldPairs) -> Config {
    Config {
        seed: 4,
        far_field_pairs: pairs,
        ..Config::default()
    }
}

/// The barycentre's displacement from t = 60 s to t = 100 s (m), by hand.
fn late_drift(cfg: &Config) -> f64 {
    let mut sim = Simulation::new(cfg);
    let barycentre = |s: &Simulation| swarm_control::cluster::barycentre(s.states());
    let at = |t: f64| (t / cfg.dt).round() as u64;
    let mut start = [0.0; 3];
    for k in 0..at(100.0) {
        if k == at(60.0) {
            start = barycentre(&sim);
        }
        let o = sim.plan(&mut |_, _| {}).unwrap();
        sim.apply(&o);
    }
    swarm_model::distance(&start, &barycentre(&sim))
}

fn summary_drift(cfg: &Config) -> f64 {
    let s = run(cfg, &SimOptions::default()).expect("run");
    s.barycentre_drift_m.expect("a whole run has a drift")
}

#[test]
fn the_summary_drift_is_the_barycentres_displacement_over_the_last_40_percent() {
    let cfg = config(FarFieldPairs::Agent);
    assert_eq!(cfg.duration_s, 100.0);
    let (hand, summary) = (late_drift(&cfg), summary_drift(&cfg));
    assert!((hand - summary).abs() <= 1e-12, "{hand} vs {summary}");
}

#[test]
fn pair_weights_keep_a_packed_swarm_in_place() {
    let agent = summary_drift(&config(FarFieldPairs::Agent));
    let symmetric = summary_drift(&config(FarFieldPairs::Symmetric));
    let product = summary_drift(&config(FarFieldPairs::Product));
    // Measured: 3.45 m (0.086 m/s, near vbar) against 0.00 m for both.
    assert!(agent > 1.0, "agent weights: drift {agent} m");
    assert!(symmetric < 0.2, "symmetric pairs: drift {symmetric} m");
    assert!(product < 0.2, "product pairs: drift {product} m");
}
