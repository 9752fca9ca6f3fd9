//! Local problems solved by hand, checked against both solvers.
//!
//! `solver_equivalence.rs` holds the fast solver to the exhaustive one; a
//! mistake they share (in `LocalProblem::stage_cost`, the rollout, the pair
//! cost) would pass it. Here the expected plan and its cost come from the
//! geometry alone: the agent starts at the origin, level (every Euler angle
//! 0, so body axes are world axes and a translation mode moves it by exactly
//! `vbar T` along one axis), its cluster members hold still, and there is no
//! far field. The cost of a distance `d > dbar` is `(d - dbar)^2 / 2`
//! (eqs. 6-7, gamma = 1).

use swarm_clf::SolveStatus;
use swarm_config::Policy;
use swarm_control::{
    solve_exhaustive, solve_fast, FarFieldSummary, LocalProblem, NeighbourTrack, Plan,
};
use swarm_model::{Mode, ModelParams};

const DBAR: f64 = 0.7875;
const DLOW: f64 = 0.45;

/// The move of one translation step, `vbar T` (m).
fn step_len() -> f64 {
    let m = ModelParams::default();
    m.vbar * m.dt
}

fn mode(sigma: u8) -> Mode {
    Mode::new(sigma).expect("a mode index of 1..=13")
}

/// Agent 0 at the origin, level, with still members at `members`.
fn problem(horizon: usize, members: &[[f64; 3]]) -> LocalProblem {
    LocalProblem {
        agent: 0,
        step: 0,
        state: [0.0; 6],
        horizon,
        policy: Policy::Full,
        model: ModelParams::default(),
        dbar: DBAR,
        dlow: DLOW,
        neighbours: members
            .iter()
            .enumerate()
            .map(|(j, &p)| NeighbourTrack {
                agent: j + 1,
                positions: vec![p; horizon],
            })
            .collect(),
        far: FarFieldSummary::empty([0.0; 3]),
        obstacles: Vec::new(),
    }
}

/// Both solvers' plans (they must agree, too).
fn both(pb: &LocalProblem) -> [(&'static str, Plan); 2] {
    [
        ("exhaustive", solve_exhaustive(pb)),
        ("fast", solve_fast(pb)),
    ]
}

fn v(d: f64) -> f64 {
    0.5 * (d - DBAR) * (d - DBAR)
}

#[test]
fn a_pair_at_two_dbar_moves_together() {
    // The member is 2 dbar ahead on +x. After t forward steps (mode 2,
    // +vbar e1) the distance is 2 dbar - t vbar T; every other sequence ends
    // each step no closer in x, so farther, and V falls with d above dbar.
    let e = step_len();
    for horizon in [1, 2, 3] {
        let pb = problem(horizon, &[[2.0 * DBAR, 0.0, 0.0]]);
        let want_cost: f64 = (1..=horizon).map(|t| v(2.0 * DBAR - t as f64 * e)).sum();
        for (name, plan) in both(&pb) {
            assert_eq!(plan.status, SolveStatus::Solved, "{name}, N = {horizon}");
            assert_eq!(plan.modes, vec![mode(2); horizon], "{name}, N = {horizon}");
            assert!(
                (plan.cost - want_cost).abs() < 1e-12,
                "{name}, N = {horizon}: cost {} vs {want_cost}",
                plan.cost
            );
            let last = plan.predicted[horizon - 1];
            assert!(
                (last[0] - horizon as f64 * e).abs() < 1e-15,
                "{name}: {last:?}"
            );
            assert!(
                (plan.min_distance - (2.0 * DBAR - horizon as f64 * e)).abs() < 1e-12,
                "{name}: min distance {}",
                plan.min_distance
            );
        }
    }
}

#[test]
fn a_pair_inside_dlow_takes_the_fallback_away_from_it() {
    // The member is dlow / 2 ahead on +x: every reachable position at t = 1
    // is within dlow - vbar T of it, so no sequence is feasible. The fallback
    // maximises the smallest predicted distance: backwards (mode 8, -vbar
    // e1) first, which no other first mode matches. With N = 1 that is the
    // plan; with N = 3 every sequence that starts with 8 and never comes
    // closer ties on that minimum (taken at t = 1), and the lexicographically
    // first of them, 8 then hold (mode 1) twice, is the one chosen.
    let e = step_len();
    let d0 = DLOW / 2.0;
    for (horizon, want) in [(1, vec![mode(8)]), (3, vec![mode(8), mode(1), mode(1)])] {
        let pb = problem(horizon, &[[d0, 0.0, 0.0]]);
        for (name, plan) in both(&pb) {
            assert_eq!(
                plan.status,
                SolveStatus::InfeasibleFallback,
                "{name}, N = {horizon}"
            );
            assert_eq!(plan.modes, want, "{name}, N = {horizon}");
            assert!(plan.cost.is_infinite(), "{name}: cost {}", plan.cost);
            assert!(
                (plan.min_distance - (d0 + e)).abs() < 1e-15,
                "{name}, N = {horizon}: min distance {}",
                plan.min_distance
            );
        }
    }
}

#[test]
fn a_tie_resolves_to_the_lexicographically_first_sequence() {
    // Two members 2 dbar away along two different axes: a step towards
    // either one costs the same, bit for bit (the two distances are the same
    // two numbers, summed in either order), and beats every other mode
    // (rotations stay put at cost dbar^2; any other translation moves away
    // from one member without nearing the other). The lower mode index wins.
    let e = step_len();
    let g = 2.0 * DBAR;
    let cases = [
        // (members, the two tied modes, the winner)
        ([[g, 0.0, 0.0], [0.0, g, 0.0]], (2, 3), 2),
        ([[0.0, g, 0.0], [g, 0.0, 0.0]], (2, 3), 2),
        ([[0.0, 0.0, g], [0.0, g, 0.0]], (3, 4), 3),
        ([[-g, 0.0, 0.0], [0.0, -g, 0.0]], (8, 9), 8),
    ];
    let want_cost = v(g - e) + v((g * g + e * e).sqrt());
    assert!(want_cost < DBAR * DBAR, "the move must beat holding still");
    for (members, (a, b), winner) in cases {
        let pb = problem(1, &members);
        for (name, plan) in both(&pb) {
            assert_eq!(plan.status, SolveStatus::Solved, "{name}");
            assert_eq!(
                plan.modes,
                vec![mode(winner)],
                "{name}: modes {a} and {b} tie for {members:?}"
            );
            assert!(
                (plan.cost - want_cost).abs() < 1e-12,
                "{name}: cost {} vs {want_cost}",
                plan.cost
            );
        }
    }
}
