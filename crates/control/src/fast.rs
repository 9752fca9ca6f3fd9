//! The fast local solver: prefix-sharing tree search with exact pruning.
//!
//! The sequences of a policy form a tree of depth N. The search walks it
//! depth first, so a prefix's states and partial cost are computed once for
//! all its completions, with `R_v`/`R_w` evaluated once per attitude
//! ([`Kinematics`]) and one stage cost shared by the children that do not
//! move (hold and the six rotations). Partial costs are summed in step order,
//! exactly as the enumerator sums them, so a sequence's cost is the same
//! number in both solvers.
//!
//! **Pruning.** For the subtree below a node at depth d, position `p_d`,
//! partial cost `P_d`, every completion costs at least
//!
//! ```text
//! P_d + sum_{t>d} [ S_t(p_k) + g_t . (p_d - p_k)
//!                   - (t-d) vbar T (max_a |g_t . c_a| + |g_t| kappa_{t-d})
//!                   - M_t (t vbar T)^2 / 2 ]
//! ```
//!
//! where `g_t = grad S_t(p_k)`, `c_a` are the columns of `R_v` at the node's
//! attitude (the world directions a translation can take), `kappa` bounds how
//! far those columns can turn in the remaining steps (`|dc| <= sqrt3 |d angles|`,
//! `|d angles| <= T wbar sqrt2 / cos(theta_max)` per rotation step), and `M_t`
//! bounds the Hessian norm of `S_t` over the ball `|p - p_k| <= t vbar T`
//! (per pair from [`PairCost::hessian_bound_over`], plus the far field's
//! curvature deficit). This is Taylor's theorem with a rigorous remainder; a
//! relative margin of 1e-9 covers rounding. A subtree is pruned only when its
//! bound is strictly above the incumbent, and equal costs are resolved by
//! comparing sequences, so the result is the enumerator's lexicographically
//! first minimum, bit for bit.

use crate::exhaustive::{fallback, min_distance};
use crate::policy::SwitchingPolicy;
use crate::problem::{LocalProblem, Plan};
use swarm_clf::{PairCost, SolveStatus};
use swarm_config::MAX_HORIZON;
use swarm_model::{position, within_angle_bounds, Kinematics, Mode, State};

const H: usize = MAX_HORIZON + 1;

struct Search<'a> {
    pb: &'a LocalProblem,
    cost: PairCost,
    n: usize,
    p0: [f64; 3],
    rho: f64,
    kappa_step: f64,
    s0: [f64; H],
    g: [[f64; 3]; H],
    gnorm: [f64; H],
    m: [f64; H],
    bounded: [bool; H],
    margin0: f64,
    prefix: [Mode; H],
    states: [State; H],
    found: bool,
    best_cost: f64,
    best_seq: [Mode; H],
    best_states: [State; H],
    /// Stage evaluations done (a measure of work, for benchmarks).
    evaluations: u64,
}

#[inline]
fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl<'a> Search<'a> {
    fn new(pb: &'a LocalProblem) -> Search<'a> {
        let cost = pb.pair_cost();
        let n = pb.horizon;
        let p0 = position(&pb.state);
        let mp = &pb.model;
        let rho = mp.vbar * mp.dt * (1.0 + 1e-9);
        let a = std::f64::consts::SQRT_2 / mp.theta_max.cos();
        let kappa_step = 3f64.sqrt() * mp.dt * mp.wbar * a * (1.0 + 1e-9);
        let mut s = Search {
            pb,
            cost,
            n,
            p0,
            rho,
            kappa_step,
            s0: [0.0; H],
            g: [[0.0; 3]; H],
            gnorm: [0.0; H],
            m: [0.0; H],
            bounded: [false; H],
            margin0: 0.0,
            prefix: [Mode::HOLD; H],
            states: [pb.state; H],
            found: false,
            best_cost: f64::INFINITY,
            best_seq: [Mode::HOLD; H],
            best_states: [pb.state; H],
            evaluations: 0,
        };
        let far_grad = {
            let f = &pb.far;
            let d = [
                p0[0] - f.centre[0],
                p0[1] - f.centre[1],
                p0[2] - f.centre[2],
            ];
            let h = &f.hessian;
            let hd = [
                h[0] * d[0] + h[1] * d[1] + h[2] * d[2],
                h[1] * d[0] + h[3] * d[1] + h[4] * d[2],
                h[2] * d[0] + h[4] * d[1] + h[5] * d[2],
            ];
            let g = f.gradient_at_centre();
            if f.count == 0 {
                [0.0; 3]
            } else {
                [
                    g[0] + f.weight * hd[0],
                    g[1] + f.weight * hd[1],
                    g[2] + f.weight * hd[2],
                ]
            }
        };
        let far_deficit = pb.far.curvature_deficit();
        let mut mag = 1.0;
        for t in 1..=n {
            let radius = t as f64 * rho;
            let mut ok = true;
            let mut g = far_grad;
            let mut m = far_deficit;
            for nb in &pb.neighbours {
                let q = nb.positions[t - 1];
                let r = [p0[0] - q[0], p0[1] - q[1], p0[2] - q[2]];
                let d = dot(&r, &r).sqrt();
                if d - radius <= pb.dlow * (1.0 + 1e-9) {
                    ok = false;
                    break;
                }
                let dv = cost.derivative(d) / d;
                for k in 0..3 {
                    g[k] += dv * r[k];
                }
                m += cost.hessian_bound_over(d - radius, d + radius);
            }
            match (ok, pb.stage_cost(&cost, t, &p0)) {
                (true, Some(v)) => {
                    s.s0[t] = v;
                    s.g[t] = g;
                    s.gnorm[t] = dot(&g, &g).sqrt();
                    s.m[t] = m * (1.0 + 1e-9);
                    s.bounded[t] = true;
                    mag += v.abs() + s.gnorm[t] * radius + m * radius * radius;
                }
                _ => s.bounded[t] = false,
            }
        }
        s.margin0 = 1e-9 * mag;
        s
    }

    /// Lower bound on every completion below a node at `depth` with position
    /// `p` and partial cost `partial`, whose translation directions are the
    /// columns of `kin` turned by at most `extra_rot` rotation steps already.
    #[inline]
    fn bound(
        &self,
        depth: usize,
        p: &[f64; 3],
        kin: &Kinematics,
        extra_rot: usize,
        partial: f64,
    ) -> f64 {
        let mut lb = partial;
        let dp = [p[0] - self.p0[0], p[1] - self.p0[1], p[2] - self.p0[2]];
        let cols = [kin.rv_column(0), kin.rv_column(1), kin.rv_column(2)];
        for t in (depth + 1)..=self.n {
            if !self.bounded[t] {
                return f64::NEG_INFINITY;
            }
            let g = &self.g[t];
            let steps = (t - depth) as f64;
            let gax = dot(g, &cols[0])
                .abs()
                .max(dot(g, &cols[1]).abs())
                .max(dot(g, &cols[2]).abs());
            let kappa = (extra_rot + t - depth - 1) as f64 * self.kappa_step;
            let reach = t as f64 * self.rho;
            lb += self.s0[t] + dot(g, &dp)
                - steps * self.rho * (gax + self.gnorm[t] * kappa)
                - 0.5 * self.m[t] * reach * reach;
        }
        lb - (self.margin0 + 1e-9 * partial.abs())
    }

    #[inline]
    fn consider(&mut self, total: f64) {
        let n = self.n;
        if !self.found
            || total < self.best_cost
            || (total == self.best_cost && self.prefix[..n] < self.best_seq[..n])
        {
            self.found = true;
            self.best_cost = total;
            self.best_seq[..n].copy_from_slice(&self.prefix[..n]);
            self.best_states[..n].copy_from_slice(&self.states[..n]);
        }
    }

    fn expand(&mut self, depth: usize, x: &State, kin: &Kinematics, partial: f64) {
        let t = depth + 1;
        let pb = self.pb;
        let here = position(x);
        let mut stay: Option<Option<f64>> = None;
        let mut children: [(f64, Mode, State, f64); 13] = [(0.0, Mode::HOLD, *x, 0.0); 13];
        let mut count = 0;
        for m in Mode::ALL {
            if !pb.policy.allows(&self.prefix[..depth], m) {
                continue;
            }
            let xc = kin.step(x, m, &pb.model);
            if !within_angle_bounds(&xc, &pb.model) {
                continue;
            }
            let c = if m.keeps_position() {
                match stay {
                    Some(c) => c,
                    None => {
                        self.evaluations += 1;
                        let c = pb.stage_cost(&self.cost, t, &here);
                        stay = Some(c);
                        c
                    }
                }
            } else {
                self.evaluations += 1;
                pb.stage_cost(&self.cost, t, &position(&xc))
            };
            let Some(c) = c else { continue };
            let pc = partial + c;
            if t == self.n {
                self.prefix[depth] = m;
                self.states[depth] = xc;
                self.consider(pc);
            } else {
                let extra = usize::from(!m.keeps_attitude());
                let lb = self.bound(t, &position(&xc), kin, extra, pc);
                if lb > self.best_cost {
                    continue;
                }
                children[count] = (lb, m, xc, pc);
                count += 1;
            }
        }
        if t == self.n {
            return;
        }
        let kids = &mut children[..count];
        kids.sort_by(|a, b| a.0.total_cmp(&b.0));
        for &(lb, m, xc, pc) in kids.iter() {
            if lb > self.best_cost {
                continue;
            }
            self.prefix[depth] = m;
            self.states[depth] = xc;
            if m.keeps_attitude() {
                self.expand(t, &xc, kin, pc);
            } else {
                let kc = Kinematics::at(&xc);
                self.expand(t, &xc, &kc, pc);
            }
        }
    }
}

/// Work done by one fast solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SearchStats {
    /// Stage-cost evaluations (each is one pass over the cluster members).
    pub evaluations: u64,
}

/// Solve with the tree search; same plan as [`crate::solve_exhaustive`].
pub fn solve_fast(pb: &LocalProblem) -> Plan {
    solve_fast_with_stats(pb).0
}

/// [`solve_fast`] with a count of the work done.
pub fn solve_fast_with_stats(pb: &LocalProblem) -> (Plan, SearchStats) {
    let mut s = Search::new(pb);
    let kin = Kinematics::at(&pb.state);
    s.expand(0, &pb.state, &kin, 0.0);
    let stats = SearchStats {
        evaluations: s.evaluations,
    };
    if !s.found {
        return (fallback(pb), stats);
    }
    let n = s.n;
    let predicted = s.best_states[..n].to_vec();
    let md = min_distance(pb, &predicted);
    (
        Plan {
            modes: s.best_seq[..n].to_vec(),
            predicted,
            cost: s.best_cost,
            status: SolveStatus::Solved,
            min_distance: md,
        },
        stats,
    )
}
