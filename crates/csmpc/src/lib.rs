//! Centralised switching MPC (cSMPC), the baseline of the paper's Table II.
//!
//! # The problem (paper eqs. 9-11, SPEC §2-§3)
//!
//! At sampling step `k` one solver sees the measured states `x_k^[i]` of all
//! `n` agents and the modes `sigma_{k-1}^[i]` they applied at step `k - 1`
//! ([`CentralProblem::prev_modes`]; `Mode::HOLD` at `k = 0`). It chooses a
//! joint plan: for every agent a mode sequence `sigma_{k}^[i] .. sigma_{k+N-1}^[i]`
//! of length `N` (the horizon). The predicted states come from the Euler
//! step of eq. 8 only ([`swarm_model::step`]):
//! `x_{k+t+1}^[i] = step(x_{k+t}^[i], sigma_{k+t}^[i])`.
//!
//! Cost (eq. 9 with the project's horizon decision, SPEC §2): the `N`
//! predicted states are scored, not `x_k`:
//!
//! ```text
//! J = sum_{t=1..N} sum_{i<j} W_ij V_ij( d_ij(x_{k+t}) )    V_ij of eqs. 6-7
//! ```
//!
//! with `W_ij = 1` (eq. 9 as written, [`CentralProblem::pair_weights`]
//! `None`) or given positive weights, constant over the horizon. The
//! simulator's `csmpc_far_field = local` weights the pairs farther apart
//! than `r_cl` at step k by `(w_i + w_j) / 2`, the local controllers'
//! far-field weights, so that `J` is half the sum of the agents' local
//! costs. Every bound below is a sum of pair terms and scales with `W_ij`.
//!
//! Constraints (eq. 11), at every predicted step `t = 1..N`:
//! `d_ij(x_{k+t}) > dlow` for every pair, and every agent's Euler angles
//! within the bounds (`swarm_model::within_angle_bounds`). A pair whose
//! barrier term is not finite (`d <= dlow`, or an overflow of `gamma`
//! within ~1e-150 m of `dlow`) counts as violating the constraint.
//!
//! Switching policy **[decision, SPEC §3]** "only one agent at a time may
//! change its dynamics": at each predicted step `t = 0..N-1` at most one
//! agent's mode differs from its own mode at step `t - 1` (at `t = 0`:
//! from `prev_modes`). A plan is therefore a *schedule*, one [`Choice`] per
//! step: [`Choice::Keep`] (nobody changes) or [`Choice::Switch`]
//! `{ agent a, mode m }` with `m` different from `a`'s current mode:
//! `1 + 12 n` choices per step, `(1 + 12 n)^N` schedules.
//!
//! Ties **\[decision\]**: among the schedules of least cost the
//! lexicographically first is returned. Choices are ordered
//! `Keep < Switch{agent 0, lowest mode index} < ... < Switch{agent 0, highest}
//! < Switch{agent 1, lowest} < ...`, i.e. by agent index ascending, then by
//! the paper's mode index `sigma` ascending (the derived `Ord` of
//! [`Choice`]); schedules are compared step 0 first. Costs are compared as
//! the from-scratch sum above, computed by one function in one fixed order
//! (stages, then pairs `i < j` in index order) by both solvers, so "equal
//! cost" is bit equality and the two solvers agree by construction.
//!
//! Infeasibility (SPEC §3): when no schedule satisfies the constraints the
//! plan returned is the schedule maximising the minimum predicted pair
//! distance over all `N` steps (angle bounds ignored; ties
//! lexicographically first), with status [`SolveStatus::InfeasibleFallback`]
//! and `cost` its (possibly infinite) `J`. [`solve`] finds it exactly by
//! enumeration when `(1 + 12 n)^N <= 200 000`; above that it uses a greedy
//! max-min rule (step by step, the first choice maximising the minimum
//! distance of "this choice, then nobody changes again"), which is not
//! guaranteed optimal. Neither case ever panics.
//!
//! # The exact solver ([`solve`]): branch and bound
//!
//! Depth-first search over the steps `t = 0..N-1`. A node at depth `t` fixes
//! the choices of steps `0..t-1`, hence the states `x_{k+t}` and the modes in
//! force. Its *baseline* is "nobody changes again": every agent keeps its
//! mode to the end of the horizon. At expansion the node computes, for each
//! future stage, every pair term of its baseline (one `O(n^2)` pass per
//! stage), their sum `B_tau`, each agent's row sum `R_a`, and the bound data
//! below. A child `Switch{a, m}` moves only agent `a`, so its cost at stage
//! `t + 1` (which no later choice can change) is `B - R_a + R'_a`: `O(n)`.
//!
//! Lower bound on the remaining stages `tau >= t + 2`. Every step moves an
//! agent by at most `vbar T` (the columns of `R_v` are unit vectors), so an
//! agent that changes its mode deviates from the baseline position by at
//! most `delta_a = q (vbar T + |b_a|)` after `q` differing steps, where
//! `|b_a|` is its baseline step length (`vbar T` if translating, else `0`).
//! This holds whatever the changes are, rotations included (a rotation only
//! redirects later translations, whose length is still `vbar T`). At stage
//! `tau` at most `tau - t - 1` agents can have changed (one per step). For a
//! set `S` of changed agents, with `u_a` their deviations, every pair term
//! satisfies, on the segment of relative positions `|w| <= rho`
//! (`rho >= delta_i + delta_j`):
//!
//! ```text
//! V(r + w) >= V(r) + grad V(r) . w - 1/2 K |w|^2,
//! K = max(0, -lambda_min(Hess V)) over distances [d - rho, d + rho]
//!   = g^3 (dbar - lo) / ((lo - dlow)^3 lo)   if lo = d - rho < dbar,   0 otherwise
//! ```
//!
//! (`g = dbar - dlow`; the Hessian of the radial `V` has eigenvalues `V''`
//! and `V'/r`; `V'' >= 0` everywhere and `V'/r < 0` only below `dbar`,
//! largest in size at `lo`; far pairs are convex, `K = 0`). Summing over the
//! pairs that touch `S`, with `1/2 K (d_i + d_j)^2 <= K d_i^2 + K d_j^2`, the
//! total decrease is at most `sum_{a in S} D_a`, where
//!
//! ```text
//! D_a = q L_a + (sum_j K_aj) delta_a^2 + sum_{j near} [V(d_aj) - min_{[d-rho, d+rho]} V]
//! ```
//!
//! where `q` is the number of differing steps and `L_a` bounds the
//! first-order decrease per differing step: the plan's step is `0` or
//! `vbar T R_v(att) e_k` (sign either way) and the baseline's is a fixed `b_a`,
//! so `g_a . (b_a - step) <= g_a . b_a + vbar T max_k |g_a . R_v(att_t) e_k|
//! + vbar T |g_a| ||R_v(att) - R_v(att_t)||`. The attitude moves by at most
//! `|d eta|_1 <= T wbar (1 + |tan theta| + 1/cos theta)` per step (the
//! columns of `R_w`; `|theta| <= theta_max` in every feasible plan), and
//! `||R_v(eta') - R_v(eta)||_2 <= |eta' - eta|_1` for the ZYX product, which
//! bounds the last term. `L_a` is also capped by the crude `|g_a| (vbar T + |b_a|)`.
//! An agent already moving along its best axis thus has `L_a ~ 0`, which is
//! what makes the bound tight in closed loop. The pair terms of stage `tau`
//! use the radius `rho = 4 tau vbar T` (absolute stage, valid from any node),
//! so a child copies its parent's pair terms and recomputes only the
//! `n - 1` pairs of the agent that switched.
//!
//! `g_a` is the gradient of `a`'s row at its baseline position and "near" are
//! the pairs with `d - rho <= dlow + 1e-9`, bounded with
//! [`PairCost::min_over`] instead of Taylor's formula (excluded from `g_a` and
//! `K`). So stage `tau` costs at least `B_tau - (sum of the largest
//! tau - t - 1 values D_a)`. For a child `Switch{a, m}` the same data of the
//! parent are used with `a` counted as changed (`q = tau - t`) plus the
//! `tau - t - 1` largest other `D_j` (`q = tau - t - 1`); this also gives an
//! `O(1)` bound for all 12 modes of one agent at once, which skips most
//! agents without evaluating a single mode. Pairs violating the constraint
//! in the baseline are left out of `B` and of every `D` (a lower bound of
//! the rest; their final term is `>= 0`); a node whose baseline violations
//! cannot be repaired (a pair farther than `rho` inside `dlow`, or more
//! agents to move than steps left, by a matching argument) is cut.
//!
//! Children are explored in increasing bound order and pruned when
//! `bound - margin > best` (strictly: ties are kept and decided by explicit
//! lexicographic comparison at the leaves). `margin = 1e-10 * M`, where `M` is
//! the sum of the magnitudes of every term that entered the bound; the
//! rounding error of these `O(n)` incremental sums is below `1e-13 M`, so the
//! bound is a true lower bound of the from-scratch cost. A leaf within the
//! margin of the incumbent is scored from scratch (or, when its predicted
//! positions are bit-identical to the incumbent's, the costs are equal and
//! only the schedules are compared).
//!
//! [`solve_brute_force`] enumerates all `(1 + 12 n)^N` schedules in
//! lexicographic order with the same cost function; it is the reference of
//! the tests.

use swarm_clf::{PairCost, SolveStatus};
use swarm_model::{distance, position, step, within_angle_bounds, Mode, ModelParams, State};

mod brute;
pub mod scenarios;
mod search;

/// One step of a joint schedule: nobody changes, or one agent switches to a
/// new mode. The derived order (`Keep` first, then by agent, then by mode
/// index) is the tie-breaking order of the crate docs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Choice {
    /// Every agent keeps the mode it had at the previous step.
    Keep,
    /// `agent` switches to `mode`, which differs from its current mode.
    Switch {
        /// Index of the agent that changes.
        agent: usize,
        /// Its new mode.
        mode: Mode,
    },
}

/// One centralised problem at sampling step `k`.
#[derive(Clone, Copy, Debug)]
pub struct CentralProblem<'a> {
    /// Measured states `x_k` of all agents.
    pub states: &'a [State],
    /// Modes applied at step `k - 1`, one per agent (`Mode::HOLD` at `k = 0`).
    pub prev_modes: &'a [Mode],
    /// Horizon `N >= 1`.
    pub horizon: usize,
    /// Model parameters (eqs. 3, 8, 11).
    pub model: ModelParams,
    /// Pair cost (eqs. 6-7) with `dlow`.
    pub cost: PairCost,
    /// Pair weights `W_ij`, row-major `n x n`, symmetric, finite and > 0;
    /// `None`: all 1 (eq. 9).
    pub pair_weights: Option<&'a [f64]>,
}

/// The solution of a [`CentralProblem`].
#[derive(Clone, Debug, PartialEq)]
pub struct CentralPlan {
    /// `modes[i][t]`: agent `i`'s mode at predicted step `k + t`, `t = 0..N-1`.
    pub modes: Vec<Vec<Mode>>,
    /// `predicted[i][t]`: agent `i`'s state `x_{k+t+1}`, `t = 0..N-1`.
    pub predicted: Vec<Vec<State>>,
    /// `J` of the plan, recomputed from scratch (may be `+inf` for a fallback).
    pub cost: f64,
    /// `Solved`, or `InfeasibleFallback` when no schedule is feasible.
    pub status: SolveStatus,
    /// Search nodes visited (children whose stage cost was evaluated, or
    /// schedules enumerated by the brute force); for benchmarks.
    pub nodes: u64,
}

impl CentralPlan {
    /// The schedule of the plan, one [`Choice`] per step, given the
    /// `prev_modes` of its problem.
    pub fn schedule(&self, prev_modes: &[Mode]) -> Vec<Choice> {
        let horizon = self.modes.first().map_or(0, Vec::len);
        (0..horizon)
            .map(|t| {
                for (agent, seq) in self.modes.iter().enumerate() {
                    let before = if t == 0 {
                        prev_modes[agent]
                    } else {
                        seq[t - 1]
                    };
                    if seq[t] != before {
                        return Choice::Switch {
                            agent,
                            mode: seq[t],
                        };
                    }
                }
                Choice::Keep
            })
            .collect()
    }
}

/// Bad input to [`solve`] or [`solve_brute_force`].
#[derive(Clone, Debug, PartialEq)]
pub enum CentralError {
    /// `states` and `prev_modes` have different lengths.
    LengthMismatch {
        /// `states.len()`.
        states: usize,
        /// `prev_modes.len()`.
        prev_modes: usize,
    },
    /// Fewer than two agents.
    TooFewAgents(usize),
    /// Horizon `N = 0`.
    ZeroHorizon,
    /// A state component of this agent is NaN or infinite.
    NonFiniteState(usize),
    /// A model or cost parameter is out of range (named).
    InvalidParameter(&'static str),
    /// [`solve_brute_force`] only: more schedules than it will enumerate.
    TooLarge {
        /// `(1 + 12 n)^N`, saturating.
        schedules: u64,
    },
}

impl std::fmt::Display for CentralError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CentralError::LengthMismatch { states, prev_modes } => {
                write!(f, "{states} states but {prev_modes} previous modes")
            }
            CentralError::TooFewAgents(n) => {
                write!(f, "{n} agents: the centralised problem needs at least 2")
            }
            CentralError::ZeroHorizon => write!(f, "horizon must be at least 1"),
            CentralError::NonFiniteState(i) => write!(f, "state of agent {i} is not finite"),
            CentralError::InvalidParameter(p) => write!(f, "invalid parameter: {p}"),
            CentralError::TooLarge { schedules } => {
                write!(
                    f,
                    "{schedules} schedules is beyond the brute-force limit {BRUTE_FORCE_LIMIT}"
                )
            }
        }
    }
}

impl std::error::Error for CentralError {}

/// Largest number of schedules [`solve_brute_force`] accepts.
pub const BRUTE_FORCE_LIMIT: u64 = 5_000_000;

/// Largest number of schedules for which [`solve`] computes the infeasible
/// fallback exactly (by enumeration) rather than greedily.
pub const EXACT_FALLBACK_LIMIT: u64 = 200_000;

/// Validated problem with derived constants.
pub(crate) struct Ctx<'a> {
    pub n: usize,
    pub h: usize,
    pub x0: &'a [State],
    pub prev: &'a [Mode],
    pub model: ModelParams,
    pub cost: PairCost,
    pub weights: Option<&'a [f64]>,
}

impl Ctx<'_> {
    /// `W_ij` (1 without weights: multiplying by it changes nothing, bit for bit).
    #[inline]
    pub fn weight(&self, i: usize, j: usize) -> f64 {
        match self.weights {
            Some(w) => w[i * self.n + j],
            None => 1.0,
        }
    }
}

fn validate<'a>(p: &CentralProblem<'a>) -> Result<Ctx<'a>, CentralError> {
    if p.states.len() != p.prev_modes.len() {
        return Err(CentralError::LengthMismatch {
            states: p.states.len(),
            prev_modes: p.prev_modes.len(),
        });
    }
    let n = p.states.len();
    if n < 2 {
        return Err(CentralError::TooFewAgents(n));
    }
    if p.horizon == 0 {
        return Err(CentralError::ZeroHorizon);
    }
    if let Some(i) = p
        .states
        .iter()
        .position(|x| x.iter().any(|v| !v.is_finite()))
    {
        return Err(CentralError::NonFiniteState(i));
    }
    let m = &p.model;
    if !(m.dt.is_finite() && m.dt > 0.0) {
        return Err(CentralError::InvalidParameter("dt must be finite and > 0"));
    }
    if !(m.vbar.is_finite() && m.vbar >= 0.0) {
        return Err(CentralError::InvalidParameter(
            "vbar must be finite and >= 0",
        ));
    }
    if !(m.wbar.is_finite() && m.wbar >= 0.0) {
        return Err(CentralError::InvalidParameter(
            "wbar must be finite and >= 0",
        ));
    }
    if [m.phi_max, m.theta_max, m.psi_max]
        .iter()
        .any(|b| b.is_nan() || *b < 0.0)
    {
        return Err(CentralError::InvalidParameter("angle bounds must be >= 0"));
    }
    let c = &p.cost;
    if !(c.dlow.is_finite() && c.dbar.is_finite() && c.dlow >= 0.0 && c.dlow < c.dbar) {
        return Err(CentralError::InvalidParameter(
            "need 0 <= dlow < dbar, both finite",
        ));
    }
    if let Some(w) = p.pair_weights {
        if w.len() != n * n {
            return Err(CentralError::InvalidParameter(
                "pair_weights must hold n x n values",
            ));
        }
        let symmetric_positive = (0..n).all(|i| {
            (0..n).all(|j| {
                let v = w[i * n + j];
                v.is_finite() && v > 0.0 && v == w[j * n + i]
            })
        });
        if !symmetric_positive {
            return Err(CentralError::InvalidParameter(
                "pair_weights must be finite, > 0 and symmetric",
            ));
        }
    }
    Ok(Ctx {
        n,
        h: p.horizon,
        x0: p.states,
        prev: p.prev_modes,
        model: p.model,
        cost: p.cost,
        weights: p.pair_weights,
    })
}

/// `(1 + 12 n)^N`, saturating.
pub fn schedule_count(n: usize, horizon: usize) -> u64 {
    let per = 1u64.saturating_add(12u64.saturating_mul(n as u64));
    let mut c = 1u64;
    for _ in 0..horizon {
        c = c.saturating_mul(per);
    }
    c
}

/// Solve the centralised problem exactly (branch and bound, see crate docs).
pub fn solve(p: &CentralProblem) -> Result<CentralPlan, CentralError> {
    let ctx = validate(p)?;
    let (found, nodes) = search::branch_and_bound(&ctx);
    match found {
        Some(schedule) => Ok(finish(&ctx, &schedule, SolveStatus::Solved, nodes)),
        None => {
            let (schedule, more) = if schedule_count(ctx.n, ctx.h) <= EXACT_FALLBACK_LIMIT {
                let r = brute::enumerate(&ctx);
                (r.maxmin_schedule, r.count)
            } else {
                brute::greedy_maxmin(&ctx)
            };
            Ok(finish(
                &ctx,
                &schedule,
                SolveStatus::InfeasibleFallback,
                nodes + more,
            ))
        }
    }
}

/// Solve by enumerating every schedule (reference for tests; refuses more
/// than [`BRUTE_FORCE_LIMIT`] schedules with [`CentralError::TooLarge`]).
pub fn solve_brute_force(p: &CentralProblem) -> Result<CentralPlan, CentralError> {
    let ctx = validate(p)?;
    let schedules = schedule_count(ctx.n, ctx.h);
    if schedules > BRUTE_FORCE_LIMIT {
        return Err(CentralError::TooLarge { schedules });
    }
    let r = brute::enumerate(&ctx);
    Ok(match r.best_schedule {
        Some(s) => finish(&ctx, &s, SolveStatus::Solved, r.count),
        None => finish(
            &ctx,
            &r.maxmin_schedule,
            SolveStatus::InfeasibleFallback,
            r.count,
        ),
    })
}

/// Build the plan of a schedule: simulate, score from scratch.
fn finish(ctx: &Ctx, schedule: &[Choice], status: SolveStatus, nodes: u64) -> CentralPlan {
    let (modes, flat) = simulate(ctx, schedule);
    let cost = plan_cost(ctx, &flat);
    let n = ctx.n;
    let predicted = (0..n)
        .map(|a| (0..ctx.h).map(|t| flat[t * n + a]).collect())
        .collect();
    CentralPlan {
        modes,
        predicted,
        cost,
        status,
        nodes,
    }
}

/// Modes `[agent][t]` and predicted states, flat `[t * n + agent]`
/// (`t = 0` is `x_{k+1}`), of a schedule.
pub(crate) fn simulate(ctx: &Ctx, schedule: &[Choice]) -> (Vec<Vec<Mode>>, Vec<State>) {
    let n = ctx.n;
    let mut cur: Vec<Mode> = ctx.prev.to_vec();
    let mut x: Vec<State> = ctx.x0.to_vec();
    let mut modes = vec![Vec::with_capacity(ctx.h); n];
    let mut flat = Vec::with_capacity(n * ctx.h);
    for c in schedule {
        if let Choice::Switch { agent, mode } = *c {
            cur[agent] = mode;
        }
        for a in 0..n {
            x[a] = step(&x[a], cur[a], &ctx.model);
            modes[a].push(cur[a]);
        }
        flat.extend_from_slice(&x);
    }
    (modes, flat)
}

/// `J` from scratch over flat predicted states `[t * n + agent]`, in the one
/// fixed summation order of the crate (stages, then pairs `i < j`).
pub(crate) fn plan_cost(ctx: &Ctx, flat: &[State]) -> f64 {
    let n = ctx.n;
    let mut j = 0.0;
    for stage in flat.chunks_exact(n) {
        for i in 0..n {
            let pi = position(&stage[i]);
            for (b, s) in stage.iter().enumerate().skip(i + 1) {
                j += ctx.weight(i, b) * ctx.cost.value(distance(&pi, &position(s)));
            }
        }
    }
    j
}

/// True when every predicted state satisfies the constraints of eq. 11.
pub(crate) fn plan_feasible(ctx: &Ctx, flat: &[State]) -> bool {
    let n = ctx.n;
    flat.iter().all(|x| within_angle_bounds(x, &ctx.model))
        && flat.chunks_exact(n).all(|stage| {
            (0..n).all(|i| {
                let pi = position(&stage[i]);
                stage[i + 1..]
                    .iter()
                    .all(|s| ctx.cost.value(distance(&pi, &position(s))).is_finite())
            })
        })
}

/// Minimum predicted pair distance over all stages.
pub(crate) fn plan_min_distance(flat: &[State], n: usize) -> f64 {
    let mut m = f64::INFINITY;
    for stage in flat.chunks_exact(n) {
        for i in 0..n {
            let pi = position(&stage[i]);
            for s in &stage[i + 1..] {
                m = m.min(distance(&pi, &position(s)));
            }
        }
    }
    m
}
