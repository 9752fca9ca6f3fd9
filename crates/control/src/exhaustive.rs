//! The reference solver: every sequence of the policy, rolled out from scratch.
//!
//! Slow on purpose and obviously right: for each sequence in lexicographic
//! order it integrates eq. 8 from `x_k`, checks the constraints of eq. 17 and
//! sums `S_1 + ... + S_N`; the first strict minimum wins. The fast solver is
//! held to return exactly this plan.

use crate::policy::SwitchingPolicy;
use crate::problem::{LocalProblem, Plan};
use swarm_clf::SolveStatus;
use swarm_model::{position, step, within_angle_bounds, Mode, State};

/// Visit every sequence the policy admits, in lexicographic order.
pub(crate) fn for_each_sequence(pb: &LocalProblem, f: &mut dyn FnMut(&[Mode])) {
    fn rec(pb: &LocalProblem, prefix: &mut Vec<Mode>, f: &mut dyn FnMut(&[Mode])) {
        if prefix.len() == pb.horizon {
            f(prefix);
            return;
        }
        for m in Mode::ALL {
            if pb.policy.allows(prefix, m) {
                prefix.push(m);
                rec(pb, prefix, f);
                prefix.pop();
            }
        }
    }
    let mut prefix = Vec::with_capacity(pb.horizon);
    rec(pb, &mut prefix, f);
}

/// Roll a sequence out from `x_k`: its states, or `None` past an angle bound.
pub(crate) fn rollout(pb: &LocalProblem, seq: &[Mode]) -> Option<Vec<State>> {
    let mut x = pb.state;
    let mut out = Vec::with_capacity(seq.len());
    for &m in seq {
        x = step(&x, m, &pb.model);
        if !within_angle_bounds(&x, &pb.model) {
            return None;
        }
        out.push(x);
    }
    Some(out)
}

/// Smallest predicted distance to a cluster member along a trajectory.
pub(crate) fn min_distance(pb: &LocalProblem, states: &[State]) -> f64 {
    states
        .iter()
        .enumerate()
        .map(|(t, x)| pb.stage_min_distance(t + 1, &position(x)))
        .fold(f64::INFINITY, f64::min)
}

/// What the fallback maximises: the smallest member distance, or with
/// obstacles the smallest slack of any constraint
/// ([`LocalProblem::stage_slack`]).
fn fallback_score(pb: &LocalProblem, states: &[State]) -> f64 {
    if pb.obstacles.is_empty() {
        return min_distance(pb, states);
    }
    states
        .iter()
        .enumerate()
        .map(|(t, x)| pb.stage_slack(t + 1, &position(x)))
        .fold(f64::INFINITY, f64::min)
}

/// Cost of a trajectory, `+inf` if it breaks the distance constraint.
pub(crate) fn trajectory_cost(pb: &LocalProblem, states: &[State]) -> f64 {
    let cost = pb.pair_cost();
    let mut acc = 0.0;
    for (t, x) in states.iter().enumerate() {
        match pb.stage_cost(&cost, t + 1, &position(x)) {
            Some(c) => acc += c,
            None => return f64::INFINITY,
        }
    }
    acc
}

/// Solve by enumeration.
pub fn solve_exhaustive(pb: &LocalProblem) -> Plan {
    let mut best: Option<(f64, Vec<Mode>, Vec<State>)> = None;
    for_each_sequence(pb, &mut |seq| {
        let Some(states) = rollout(pb, seq) else {
            return;
        };
        let c = trajectory_cost(pb, &states);
        if c.is_finite() && best.as_ref().is_none_or(|b| c < b.0) {
            best = Some((c, seq.to_vec(), states));
        }
    });
    match best {
        Some((cost, modes, predicted)) => {
            let md = min_distance(pb, &predicted);
            Plan {
                modes,
                predicted,
                cost,
                status: SolveStatus::Solved,
                min_distance: md,
            }
        }
        None => fallback(pb),
    }
}

/// The infeasibility fallback shared by both solvers (SPEC §3): among the
/// sequences that respect the angle bounds, the first that maximises the
/// smallest predicted distance to a cluster member (with obstacles: the
/// smallest slack of any constraint). If none respects the angle bounds (a
/// state already outside them), hold still.
pub fn fallback(pb: &LocalProblem) -> Plan {
    let mut best: Option<(f64, Vec<Mode>, Vec<State>)> = None;
    for_each_sequence(pb, &mut |seq| {
        let Some(states) = rollout(pb, seq) else {
            return;
        };
        let score = fallback_score(pb, &states);
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, seq.to_vec(), states));
        }
    });
    let (_, modes, predicted) = best.unwrap_or_else(|| {
        let modes = vec![Mode::HOLD; pb.horizon];
        let predicted = vec![pb.state; pb.horizon];
        (0.0, modes, predicted)
    });
    let md = min_distance(pb, &predicted);
    let cost = trajectory_cost(pb, &predicted);
    Plan {
        modes,
        predicted,
        cost,
        status: SolveStatus::InfeasibleFallback,
        min_distance: md,
    }
}
