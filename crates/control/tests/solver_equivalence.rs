//! The fast solver returns exactly the enumerator's optimum: same sequence,
//! same cost bit for bit, same predicted states, same status; for every
//! policy and N = 1..4, on at least 1000 random problems each (a quarter
//! of them with per-pair far weights), on problems
//! at an aggregated swarm's equilibrium (where costs differ only at second
//! order and the sequences that stay in place tie exactly), and on local
//! problems recorded from a simulated aggregated 20-agent swarm.

mod common;
use common as random_problems;

use swarm_config::Policy;
use swarm_control::{
    solve_exhaustive, solve_fast, FarFieldSummary, LocalProblem, Plan, SolveStatus,
};

/// Both solvers on one problem; they must agree exactly.
fn same_plan(pb: &LocalProblem, what: &str) -> Plan {
    let a = solve_exhaustive(pb);
    let b = solve_fast(pb);
    assert_eq!(a.modes, b.modes, "{what}: sequences differ");
    assert_eq!(
        a.cost.to_bits(),
        b.cost.to_bits(),
        "{what}: cost {} vs {}",
        a.cost,
        b.cost
    );
    assert_eq!(a.status, b.status, "{what}");
    assert_eq!(a.predicted.len(), b.predicted.len(), "{what}");
    for (x, y) in a.predicted.iter().zip(&b.predicted) {
        assert_eq!(x.map(f64::to_bits), y.map(f64::to_bits), "{what}");
    }
    assert_eq!(a.min_distance.to_bits(), b.min_distance.to_bits(), "{what}");
    a
}

/// The far points weighed each on its own, as `far_field_pairs =
/// symmetric | product` weigh them (weights up to 3, which `product` gives
/// a swarm's outermost pairs).
fn pair_weighted(pb: &LocalProblem, far_points: &[[f64; 3]], seed: u64) -> FarFieldSummary {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xfa7);
    let pairs: Vec<([f64; 3], f64)> = far_points
        .iter()
        .map(|&q| (q, rng.gen_range(0.001..3.0)))
        .collect();
    FarFieldSummary::from_weighted_point_values(pb.far.centre, &pairs, pb.dbar)
}

fn check(policy: Policy, horizon: usize, count: u64) -> (u64, u64) {
    let mut infeasible = 0;
    let mut differs_from_hold = 0;
    for seed in 0..count {
        let (mut pb, far_points) = random_problems::problem(
            seed * 31 + horizon as u64 * 7 + policy as u64,
            horizon,
            policy,
        );
        if seed % 4 == 3 {
            pb.far = pair_weighted(&pb, &far_points, seed);
        }
        let a = same_plan(&pb, &format!("seed {seed} policy {policy} N {horizon}"));
        if a.status == SolveStatus::InfeasibleFallback {
            infeasible += 1;
        }
        if a.modes.iter().any(|m| m.index() != 1) {
            differs_from_hold += 1;
        }
    }
    (infeasible, differs_from_hold)
}

#[test]
fn fast_equals_exhaustive_all_policies_n1_to_n3() {
    let mut infeasible = 0;
    for policy in Policy::ALL.iter().copied() {
        for horizon in 1..=3 {
            let (inf, moved) = check(policy, horizon, 1000);
            // The generator must exercise both outcomes, or the test proves little.
            assert!(
                moved > 500,
                "{policy} N={horizon}: only {moved} non-trivial plans"
            );
            infeasible += inf;
        }
    }
    assert!(infeasible > 0, "no infeasible instance generated");
}

#[test]
fn fast_equals_exhaustive_all_policies_n4() {
    for policy in Policy::ALL.iter().copied() {
        let (_, moved) = check(policy, 4, 1000);
        assert!(moved > 500);
    }
}

/// Equilibrium problems: returns (plans that never move, plans that move).
fn check_equilibrium(policy: Policy, horizon: usize, count: u64) -> (u64, u64) {
    let (mut stays, mut moves) = (0, 0);
    for seed in 0..count {
        let pb = random_problems::equilibrium(
            seed * 131 + horizon as u64 * 17 + policy as u64,
            horizon,
            policy,
        );
        let a = same_plan(
            &pb,
            &format!("equilibrium seed {seed} policy {policy} N {horizon}"),
        );
        if a.modes.iter().all(|m| m.keeps_position()) {
            stays += 1;
        } else {
            moves += 1;
        }
    }
    (stays, moves)
}

#[test]
fn fast_equals_exhaustive_at_equilibrium_n1_to_n3() {
    for policy in Policy::ALL.iter().copied() {
        for horizon in 1..=3 {
            let (stays, moves) = check_equilibrium(policy, horizon, 400);
            // Both the tied stay-in-place optimum and moves must occur.
            assert!(
                stays > 80 && moves > 80,
                "{policy} N={horizon}: {stays} stay, {moves} move"
            );
        }
    }
}

#[test]
fn fast_equals_exhaustive_at_equilibrium_n4() {
    for policy in Policy::ALL.iter().copied() {
        let (stays, moves) = check_equilibrium(policy, 4, 150);
        assert!(
            stays > 15 && moves > 15,
            "{policy}: {stays} stay, {moves} move"
        );
    }
}

/// Obstacles as hard constraints (`docs/decisions.md`, "Obstacles"): on
/// random problems with one to three obstacles placed so that they bind
/// (some at the clearance's edge, some moving towards the agent), the fast
/// solver still returns the enumerator's plan bit for bit, every plan it
/// calls solved keeps every obstacle clear, and some problems become
/// infeasible because of them.
#[test]
fn fast_equals_exhaustive_with_obstacles() {
    use rand::{Rng, SeedableRng};
    let mut infeasible = 0;
    let mut changed = 0;
    for policy in Policy::ALL.iter().copied() {
        for horizon in 1..=3 {
            for seed in 0..300u64 {
                let s = seed * 131 + horizon as u64 * 17 + policy as u64;
                let (mut pb, _) = random_problems::problem(s, horizon, policy);
                let free = solve_exhaustive(&pb);
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s ^ 0x0b57_ac1e);
                let p0 = [pb.state[0], pb.state[1], pb.state[2]];
                let step = pb.model.vbar * pb.model.dt;
                for _ in 0..rng.gen_range(1..=3) {
                    let dir = random_problems::unit(&mut rng);
                    let clearance = rng.gen_range(0.2..1.0);
                    // At the edge: within a few steps of motion of binding.
                    let d = clearance + rng.gen_range(-0.5..4.0) * step;
                    let centre = [p0[0] + d * dir[0], p0[1] + d * dir[1], p0[2] + d * dir[2]];
                    let speed = if rng.gen_bool(0.5) {
                        rng.gen_range(0.0..2.0) * pb.model.vbar
                    } else {
                        0.0
                    };
                    let positions = (1..=horizon)
                        .map(|t| {
                            let s = t as f64 * speed * pb.model.dt;
                            [
                                centre[0] - s * dir[0],
                                centre[1] - s * dir[1],
                                centre[2] - s * dir[2],
                            ]
                        })
                        .collect();
                    pb.obstacles.push(swarm_control::ObstacleTrack {
                        positions,
                        clearance,
                    });
                }
                pb.validate().unwrap();
                let a = same_plan(
                    &pb,
                    &format!("obstacles seed {seed} policy {policy} N {horizon}"),
                );
                if a.status == SolveStatus::InfeasibleFallback {
                    infeasible += 1;
                } else {
                    for (t, x) in a.predicted.iter().enumerate() {
                        for o in &pb.obstacles {
                            let q = o.positions[t];
                            let d = ((x[0] - q[0]).powi(2)
                                + (x[1] - q[1]).powi(2)
                                + (x[2] - q[2]).powi(2))
                            .sqrt();
                            assert!(
                                d > o.clearance,
                                "seed {seed}: a solved plan enters an obstacle"
                            );
                        }
                    }
                }
                if a.modes != free.modes {
                    changed += 1;
                }
            }
        }
    }
    assert!(
        infeasible > 20,
        "obstacles never made a problem infeasible: {infeasible}"
    );
    assert!(changed > 100, "obstacles changed only {changed} plans");
}

/// Local problems recorded from the 20-agent swarm of `solve_profile`
/// (`SOLVE_PROFILE_DUMP=... cargo run --release -p swarm-sim --example
/// solve_profile -- 20 80`, a subset), re-solved as recorded and under
/// every policy and horizon 1..3.
#[test]
fn fast_equals_exhaustive_on_recorded_swarm_problems() {
    let text = include_str!("data/aggregated_swarm_20.json");
    let problems: Vec<LocalProblem> = serde_json::from_str(text).unwrap();
    assert!(problems.len() >= 30);
    for (k, pb) in problems.iter().enumerate() {
        pb.validate().unwrap();
        same_plan(pb, &format!("recorded problem {k}"));
        for policy in Policy::ALL.iter().copied() {
            for horizon in 1..=3 {
                let mut q = pb.clone();
                q.policy = policy;
                q.horizon = horizon;
                for nb in &mut q.neighbours {
                    nb.positions.truncate(horizon);
                }
                same_plan(&q, &format!("recorded problem {k} {policy} N {horizon}"));
            }
        }
    }
}
