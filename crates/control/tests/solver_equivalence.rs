//! The fast solver returns exactly the enumerator's optimum: same sequence,
//! same cost bit for bit, same predicted states, same status; for every
//! policy and N = 1..4, on at least 1000 random problems each.

mod common;
use common as random_problems;

use swarm_config::Policy;
use swarm_control::{solve_exhaustive, solve_fast, SolveStatus};

fn check(policy: Policy, horizon: usize, count: u64) -> (u64, u64) {
    let mut infeasible = 0;
    let mut differs_from_hold = 0;
    for seed in 0..count {
        let (pb, _) = random_problems::problem(
            seed * 31 + horizon as u64 * 7 + policy as u64,
            horizon,
            policy,
        );
        let a = solve_exhaustive(&pb);
        let b = solve_fast(&pb);
        assert_eq!(
            a.modes, b.modes,
            "seed {seed} policy {policy} N {horizon}: sequences differ"
        );
        assert_eq!(
            a.cost.to_bits(),
            b.cost.to_bits(),
            "seed {seed}: cost {} vs {}",
            a.cost,
            b.cost
        );
        assert_eq!(a.status, b.status);
        for (x, y) in a.predicted.iter().zip(&b.predicted) {
            assert_eq!(x.map(f64::to_bits), y.map(f64::to_bits));
        }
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
