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
//! **Pruning.** Around `p_k`, Taylor's theorem with an exact Hessian gives
//! for every stage and every `p` with `|p - p_k| <= t vbar T`:
//!
//! ```text
//! S_t(p) >= S_t(p_k) + g_t . d + d' H_t d / 2 - K_t (t vbar T)^3 / 6,      d = p - p_k
//! ```
//!
//! with `g_t`, `H_t` the gradient and Hessian of `S_t` at `p_k` (the far
//! field is an exact quadratic) and `K_t` a bound on the third derivatives
//! over that ball ([`PairCost::third_order_bound_over`]). Below a node at
//! position `p_d` the displacement still to come, `e`, has
//! `|e| <= (t - d) vbar T` and points along the body axes the node's
//! attitude allows, turned by at most `kappa` (`|dc| <= sqrt3 |d angles|`,
//! `|d angles| <= T wbar sqrt2 / cos(theta_max)` per rotation step). With
//! `c = p_d - p_k` the quadratic term splits exactly into
//! `q(c) + grad q(c) . e + e' H e / 2`, bounded below using the smallest
//! eigenvalue of `H_t` and either the reachable axes or Cauchy-Schwarz,
//! whichever is larger. The bound is tight to third order, which is what
//! lets the search prune near equilibrium, where the gradient vanishes.
//! A relative margin of 1e-9 covers rounding. A subtree is pruned only when
//! its bound is strictly above the incumbent, and equal costs are resolved
//! by comparing sequences, so the result is the enumerator's
//! lexicographically first minimum, bit for bit.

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
    /// `S_t(p_k)`.
    s0: [f64; H],
    /// `grad S_t(p_k)`.
    g: [[f64; 3]; H],
    /// `Hess S_t(p_k)` as `[xx, xy, xz, yy, yz, zz]`.
    hess: [[f64; 6]; H],
    /// A lower bound on the smallest eigenvalue of `hess[t]`.
    lam: [f64; H],
    /// Third-order Taylor remainder bound over `|p - p_k| <= t vbar T`.
    rem: [f64; H],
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

#[inline]
fn sym_mul(h: &[f64; 6], v: &[f64; 3]) -> [f64; 3] {
    [
        h[0] * v[0] + h[1] * v[1] + h[2] * v[2],
        h[1] * v[0] + h[3] * v[1] + h[4] * v[2],
        h[2] * v[0] + h[4] * v[1] + h[5] * v[2],
    ]
}

/// Smallest eigenvalue of a symmetric 3x3 matrix (closed form), lowered by a
/// relative safety margin so that it is a lower bound despite rounding.
fn min_eigenvalue(h: &[f64; 6]) -> f64 {
    let (a, b, c, d, e, f) = (h[0], h[1], h[2], h[3], h[4], h[5]);
    let p1 = b * b + c * c + e * e;
    let scale = a.abs() + d.abs() + f.abs() + 2.0 * (b.abs() + c.abs() + e.abs());
    let lam = if p1 == 0.0 {
        a.min(d).min(f)
    } else {
        let q = (a + d + f) / 3.0;
        let p2 = (a - q).powi(2) + (d - q).powi(2) + (f - q).powi(2) + 2.0 * p1;
        let p = (p2 / 6.0).sqrt();
        let (ba, bd, bf) = ((a - q) / p, (d - q) / p, (f - q) / p);
        let (bb, bc, be) = (b / p, c / p, e / p);
        let det = ba * (bd * bf - be * be) - bb * (bb * bf - be * bc) + bc * (bb * be - bd * bc);
        let r = (det / 2.0).clamp(-1.0, 1.0);
        let phi = r.acos() / 3.0;
        q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos()
    };
    lam - 1e-9 * scale - 1e-300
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
            hess: [[0.0; 6]; H],
            lam: [0.0; H],
            rem: [0.0; H],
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
        // The far field is an exact quadratic: its gradient at p_k and its Hessian.
        let f = &pb.far;
        let (far_g, far_h) = if f.count == 0 {
            ([0.0; 3], [0.0; 6])
        } else {
            let d = [
                p0[0] - f.centre[0],
                p0[1] - f.centre[1],
                p0[2] - f.centre[2],
            ];
            let hd = sym_mul(&f.hessian, &d);
            let g = [0, 1, 2].map(|k| f.weight * (f.gradient[k] + hd[k]));
            (g, f.hessian.map(|v| f.weight * v))
        };
        let mut mag = 1.0;
        for t in 1..=n {
            let radius = t as f64 * rho;
            let mut ok = true;
            let mut g = far_g;
            let mut h = far_h;
            let mut k3 = 0.0;
            for nb in &pb.neighbours {
                let q = nb.positions[t - 1];
                let r = [p0[0] - q[0], p0[1] - q[1], p0[2] - q[2]];
                let d = dot(&r, &r).sqrt();
                if d - radius <= pb.dlow * (1.0 + 1e-9) {
                    ok = false;
                    break;
                }
                let u = [r[0] / d, r[1] / d, r[2] / d];
                let v1 = cost.derivative(d);
                let v2 = cost.second_derivative(d);
                for k in 0..3 {
                    g[k] += v1 * u[k];
                }
                // Hess = V'' u u' + (V'/d) (I - u u')
                let t1 = v1 / d;
                let idx = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];
                for (m, &(i, j)) in idx.iter().enumerate() {
                    h[m] += (v2 - t1) * u[i] * u[j] + if i == j { t1 } else { 0.0 };
                }
                k3 += cost.third_order_bound_over(d - radius, d + radius);
            }
            match (ok, pb.stage_cost(&cost, t, &p0)) {
                (true, Some(v)) => {
                    s.s0[t] = v;
                    s.g[t] = g;
                    s.hess[t] = h;
                    s.lam[t] = min_eigenvalue(&h);
                    s.rem[t] = k3 * radius.powi(3) / 6.0 * (1.0 + 1e-6);
                    s.bounded[t] = true;
                    let hn: f64 = h.iter().map(|x| x.abs()).sum();
                    mag += v.abs() + dot(&g, &g).sqrt() * radius + hn * radius * radius + s.rem[t];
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
    ///
    /// Per remaining step t, with `c = p - p_k`, `q(c) = g.c + c'Hc/2` and
    /// `e` the displacement still to come (`|e| <= (t-d) vbar T`):
    /// `S_t >= S_t(p_k) + q(c) + grad q(c).e + lam |e|^2 / 2 - rem_t`, and
    /// `grad q(c).e` is bounded both along the reachable body axes and by
    /// Cauchy-Schwarz; the larger of the two bounds is used.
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
        let c = [p[0] - self.p0[0], p[1] - self.p0[1], p[2] - self.p0[2]];
        let cols = [kin.rv_column(0), kin.rv_column(1), kin.rv_column(2)];
        for t in (depth + 1)..=self.n {
            if !self.bounded[t] {
                return f64::NEG_INFINITY;
            }
            let hc = sym_mul(&self.hess[t], &c);
            let g = &self.g[t];
            let gq = [g[0] + hc[0], g[1] + hc[1], g[2] + hc[2]];
            let qc = dot(g, &c) + 0.5 * dot(&c, &hc);
            let gqn = dot(&gq, &gq).sqrt();
            let lam = self.lam[t];
            let reach = (t - depth) as f64 * self.rho;
            let kappa = (extra_rot + t - depth - 1) as f64 * self.kappa_step;
            let gax = dot(&gq, &cols[0])
                .abs()
                .max(dot(&gq, &cols[1]).abs())
                .max(dot(&gq, &cols[2]).abs());
            let curv = if lam < 0.0 {
                0.5 * lam * reach * reach
            } else {
                0.0
            };
            let lin = -(gax + gqn * kappa) * reach + curv;
            let quad = if lam > 0.0 && gqn <= lam * reach {
                -gqn * gqn / (2.0 * lam)
            } else {
                -gqn * reach + 0.5 * lam * reach * reach
            };
            lb += self.s0[t] + qc + lin.max(quad) - self.rem[t];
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
