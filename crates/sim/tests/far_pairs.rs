//! `far_field_pairs`: with agent weights (`agent`, the default) the pull
//! of i on j is not the pull of j on i, and a packed swarm can travel as a
//! whole; with pair weights (`symmetric`) every pair pulls both ways alike
//! and the packed swarm stays where it is (`docs/decisions.md`, "Far
//! field: symmetric pairs").

use swarm_config::{Config, FarFieldPairs};
use swarm_sim::Simulation;

/// The barycentre's displacement from t = 60 s to t = 100 s (m).
fn late_drift(pairs: FarFieldPairs) -> f64 {
    let cfg = Config {
        seed: 4,
        far_field_pairs: pairs,
        ..Config::default()
    };
    let mut sim = Simulation::new(&cfg);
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

#[test]
fn symmetric_pairs_keep_a_packed_swarm_in_place() {
    let agent = late_drift(FarFieldPairs::Agent);
    let symmetric = late_drift(FarFieldPairs::Symmetric);
    // Measured: 3.45 m (0.086 m/s, near vbar) against 0.00 m.
    assert!(agent > 1.0, "agent weights: drift {agent} m");
    assert!(symmetric < 0.2, "symmetric pairs: drift {symmetric} m");
}
