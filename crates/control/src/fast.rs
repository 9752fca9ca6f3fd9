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
//!
//! Near an aggregated swarm's equilibrium the costs of sequences differ only
//! at second order, so three refinements make the bound bite there:
//!
//! * **Children are bounded before they are evaluated**: a child's own
//!   stage cost is replaced by its Taylor bound with the remainder at the
//!   child's actual displacement `|p - p_k|` (`Search::stage_lower`), and
//!   the stage cost is computed only if the subtree bound still does not
//!   exceed the incumbent.
//! * **A node one step before the end** bounds its children separately:
//!   those that stay at its position, and its six translations
//!   `p +- |e| u_a` along its body axes, with the positive curvature
//!   `u_a' H u_a |e|^2 / 2` that makes every move cost more near an
//!   equilibrium (`Search::tail_last`).
//! * **Exact duplicates are skipped**: under a prefix-independent policy,
//!   `(rotation, hold)` reaches the same state with the same stage costs as
//!   the lexicographically earlier `(hold, rotation)`, and a rotation at the
//!   last step costs the same as hold; such sequences can never be the
//!   enumerator's first minimum. Stays at `p_k` reuse `S_t(p_k)`.
//!
//! None of this changes how a sequence's cost is computed: every cost that
//! is compared is `LocalProblem::stage_cost` summed in step order.

use crate::exhaustive::{fallback, min_distance};
use crate::policy::SwitchingPolicy;
use crate::problem::{LocalProblem, Plan};
use swarm_clf::{PairCost, SolveStatus};
use swarm_config::{Policy, MAX_HORIZON};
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
    /// `rem[t] / (t vbar T)^3`: the remainder at a displacement of length r
    /// is at most `rem_coef[t] r^3`.
    rem_coef: [f64; H],
    /// `S_t(p_k)` including infeasibility, reused by nodes that never moved.
    s0_opt: [Option<f64>; H],
    /// An upper bound on the spectral norm of `hess[t]` (Frobenius).
    hnorm: [f64; H],
    /// A lower bound on the length of one translation step.
    step_lo: f64,
    /// Per mode (index - 1): hold or a rotation.
    keeps_position: [bool; 13],
    /// Per mode (index - 1): hold or a translation.
    keeps_attitude: [bool; 13],
    /// The policy's admissible next modes do not depend on the prefix, and
    /// hold is one of them (see [`Search::expand`]).
    prefix_free: bool,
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
            rem_coef: [0.0; H],
            s0_opt: [None; H],
            hnorm: [0.0; H],
            step_lo: mp.vbar * mp.dt * (1.0 - 1e-9),
            keeps_position: Mode::ALL.map(Mode::keeps_position),
            keeps_attitude: Mode::ALL.map(Mode::keeps_attitude),
            prefix_free: matches!(pb.policy, Policy::Full | Policy::Nonholonomic)
                && pb.policy.allows(&[], Mode::HOLD),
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
            let here = pb.stage_cost(&cost, t, &p0);
            s.s0_opt[t] = here;
            match (ok, here) {
                (true, Some(v)) => {
                    s.s0[t] = v;
                    s.g[t] = g;
                    s.hess[t] = h;
                    s.lam[t] = min_eigenvalue(&h);
                    s.hnorm[t] = (h[0] * h[0]
                        + h[3] * h[3]
                        + h[5] * h[5]
                        + 2.0 * (h[1] * h[1] + h[2] * h[2] + h[4] * h[4]))
                        .sqrt()
                        * (1.0 + 1e-9);
                    s.rem[t] = k3 * radius.powi(3) / 6.0 * (1.0 + 1e-6);
                    s.rem_coef[t] = k3 / 6.0 * (1.0 + 1e-6);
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

    /// The rounding allowance of a bound whose partial cost is `partial`.
    #[inline]
    fn margin(&self, partial: f64) -> f64 {
        self.margin0 + 1e-9 * partial.abs()
    }

    /// Lower bound on the cost still to come below a node at `depth` with
    /// position `p` (steps `depth + 1 ..= N`), `-inf` when some step has no
    /// Taylor model. `axes` must describe `kin` (see [`Axes`]); a node one
    /// step before the end uses [`Search::tail_last`].
    #[inline]
    fn tail(
        &self,
        depth: usize,
        p: &[f64; 3],
        kin: &Kinematics,
        axes: &Axes,
        extra_rot: usize,
        stays_dup: bool,
    ) -> f64 {
        if depth == self.n {
            0.0
        } else if depth + 1 == self.n {
            self.tail_last(p, axes, extra_rot, stays_dup)
        } else {
            self.tail_ball(depth, p, kin, extra_rot)
        }
    }

    /// The tail bound of a node at `depth`, position `p`, whose translation
    /// directions are the columns of `kin` turned by at most `extra_rot`
    /// rotation steps already.
    ///
    /// Per remaining step t, with `c = p - p_k`, `q(c) = g.c + c'Hc/2` and
    /// `e` the displacement still to come (`|e| <= (t-d) vbar T`):
    /// `S_t >= S_t(p_k) + q(c) + grad q(c).e + lam |e|^2 / 2 - rem_t`, and
    /// `grad q(c).e` is bounded both along the reachable body axes and by
    /// Cauchy-Schwarz; the larger of the two bounds is used.
    #[inline]
    fn tail_ball(&self, depth: usize, p: &[f64; 3], kin: &Kinematics, extra_rot: usize) -> f64 {
        let mut lb = 0.0;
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
        lb
    }

    /// The tail bound of a node at depth `N - 1` with position
    /// `p = p_k + c`: the smaller of a bound on its children that stay at
    /// `p` (none when `stays_dup`: they can never be the first minimum) and
    /// a bound on its six translation children `p + e`, `e = +-|e| u_a`,
    /// `|e|` in `[step_lo, rho]`, `u_a` a body axis of the node, which is
    /// the axis `u'_a` of [`Axes`] turned by at most `kappa`:
    ///
    /// ```text
    /// S_N(p + e) >= S_N(p_k) + q(c) + grad q(c).e + e' H e / 2 - K (|c| + rho)^3 / 6
    /// grad q(c).e >= -rho (|grad q(c).u'_a| + |grad q(c)| kappa)
    /// u_a' H u_a  >= u'_a' H u'_a - 2 kappa |H|
    /// ```
    ///
    /// with `K (|c| + rho)^3 / 6` the third-order remainder along the
    /// segment from `p_k` (within the ball of `rem[N]`).
    #[inline]
    fn tail_last(&self, p: &[f64; 3], axes: &Axes, extra_rot: usize, stays_dup: bool) -> f64 {
        let t = self.n;
        if !self.bounded[t] {
            return f64::NEG_INFINITY;
        }
        let c = [p[0] - self.p0[0], p[1] - self.p0[1], p[2] - self.p0[2]];
        let hc = sym_mul(&self.hess[t], &c);
        let g = &self.g[t];
        let qc = dot(g, &c) + 0.5 * dot(&c, &hc);
        let cn = dot(&c, &c).sqrt();
        let coef = self.rem_coef[t];
        let stay = if stays_dup {
            f64::INFINITY
        } else {
            qc - coef * cn * cn * cn
        };
        let rho = self.rho;
        let mut step_min = f64::INFINITY;
        if extra_rot == 0 {
            for a in 0..3 {
                // grad q(c).u = g.u + c.(H u)
                let gu = axes.gu[a] + dot(&c, &axes.hu[a]);
                let v = -rho * gu.abs() + axes.half_curv[a];
                step_min = step_min.min(v);
            }
        } else {
            let kappa = extra_rot as f64 * self.kappa_step;
            let gq = [g[0] + hc[0], g[1] + hc[1], g[2] + hc[2]];
            let gqn = dot(&gq, &gq).sqrt();
            for a in 0..3 {
                let gu = axes.gu[a] + dot(&c, &axes.hu[a]);
                let curv = axes.uhu[a] - 2.0 * kappa * self.hnorm[t];
                let len = if curv > 0.0 { self.step_lo } else { rho };
                let v = -rho * (gu.abs() + gqn * kappa) + 0.5 * curv * len * len;
                step_min = step_min.min(v);
            }
        }
        let r = cn + rho;
        let trans = qc + step_min - coef * r * r * r;
        self.s0[t] + stay.min(trans)
    }

    /// Lower bound on `S_t(p)` for `|p - p_k| <= t vbar T` (`bounded[t]`):
    /// the Taylor model at `p_k` with the remainder at the actual
    /// displacement `|p - p_k|` rather than at the radius of the ball.
    #[inline]
    fn stage_lower(&self, t: usize, p: &[f64; 3]) -> f64 {
        if !self.bounded[t] {
            return f64::NEG_INFINITY;
        }
        let c = [p[0] - self.p0[0], p[1] - self.p0[1], p[2] - self.p0[2]];
        let hc = sym_mul(&self.hess[t], &c);
        let r2 = dot(&c, &c);
        let r3 = r2 * r2.sqrt();
        self.s0[t] + dot(&self.g[t], &c) + 0.5 * dot(&c, &hc) - self.rem_coef[t] * r3
    }

    /// The last step's data along the columns of `kin` (for the children of
    /// a node at depth `N - 2`, bounded by [`Search::tail_last`]).
    fn axes(&self, kin: &Kinematics) -> Axes {
        let t = self.n;
        let mut ax = Axes::default();
        let h2 = self.step_lo * self.step_lo;
        let r2 = self.rho * self.rho;
        for a in 0..3 {
            let u = kin.rv_column(a);
            let hu = sym_mul(&self.hess[t], &u);
            ax.hu[a] = hu;
            ax.gu[a] = dot(&self.g[t], &u);
            ax.uhu[a] = dot(&u, &hu);
            ax.half_curv[a] = 0.5 * ax.uhu[a] * if ax.uhu[a] > 0.0 { h2 } else { r2 };
        }
        ax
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

    /// `S_t` at a node's own position (the children that do not move).
    #[inline]
    fn stay_cost(&mut self, t: usize, here: &[f64; 3]) -> Option<f64> {
        if here.map(f64::to_bits) == self.p0.map(f64::to_bits) {
            return self.s0_opt[t];
        }
        self.evaluations += 1;
        self.pb.stage_cost(&self.cost, t, here)
    }

    /// Expand a node at `depth` with state `x` and partial cost `partial`.
    ///
    /// Every child is first bounded with [`Search::stage_lower`] in place
    /// of its stage cost, and its stage cost is computed only if that bound
    /// does not exceed the incumbent; then its subtree is bounded again
    /// with the exact partial cost.
    ///
    /// `stays_dup` says that the node's last mode was a rotation applied at
    /// a state that also admits hold, under a policy whose admissible next
    /// modes do not depend on the prefix: then `prefix + (hold)` reaches the
    /// same state with the same partial cost (the same stage costs, at the
    /// same positions) as the lexicographically earlier
    /// `prefix[..depth-1] + (hold, rotation)`, so its subtree can never hold
    /// the enumerator's first minimum, and at the last step neither can any
    /// child that stays in place.
    fn expand(&mut self, depth: usize, x: &State, kin: &Kinematics, partial: f64, stays_dup: bool) {
        let t = depth + 1;
        let n = self.n;
        let leaf = t == n;
        let pb = self.pb;
        let here = position(x);
        let prefix_free = self.prefix_free && within_angle_bounds(x, &pb.model);
        let axes = if t + 1 == n && self.bounded[n] {
            self.axes(kin)
        } else {
            Axes::default()
        };
        let mut stay: Option<Option<f64>> = None;
        let mut stay_pre: Option<f64> = None;
        let mut hold_done = false;
        // Children are bounded with this node's axes (`kin`); a rotated
        // child's own axes are within `kappa_step` of them.
        let mut children: [(f64, Mode, State, f64); 13] = [(0.0, Mode::HOLD, *x, 0.0); 13];
        let mut count = 0;
        for (i, m) in Mode::ALL.into_iter().enumerate() {
            let keeps = self.keeps_position[i];
            let rotates = !self.keeps_attitude[i];
            if keeps && ((stays_dup && (leaf || !rotates)) || (leaf && hold_done)) {
                // A stay at the last step after hold was handled: same
                // total as the hold child, lexicographically later.
                continue;
            }
            if !pb.policy.allows(&self.prefix[..depth], m) {
                continue;
            }
            let xc = kin.step(x, m, &pb.model);
            if !within_angle_bounds(&xc, &pb.model) {
                continue;
            }
            if leaf && !rotates {
                hold_done = true;
            }
            let extra = usize::from(rotates);
            let dup = prefix_free && rotates;
            let (c, tail) = if keeps {
                if self.found {
                    // One bound for all the stays: the weakest one (a
                    // rotation, stays not dominated) holds for each.
                    let pre = match stay_pre {
                        Some(v) => v,
                        None => {
                            let tl = self.tail(t, &here, kin, &axes, 1, false);
                            let ps = partial + self.stage_lower(t, &here);
                            let v = ps + tl - self.margin(ps);
                            stay_pre = Some(v);
                            v
                        }
                    };
                    if pre > self.best_cost {
                        continue;
                    }
                }
                let c = match stay {
                    Some(c) => c,
                    None => {
                        let c = self.stay_cost(t, &here);
                        stay = Some(c);
                        c
                    }
                };
                let tail = if leaf {
                    0.0
                } else {
                    self.tail(t, &here, kin, &axes, extra, dup)
                };
                (c, tail)
            } else {
                let pos = position(&xc);
                let tail = self.tail(t, &pos, kin, &axes, 0, false);
                if self.found {
                    let ps = partial + self.stage_lower(t, &pos);
                    if ps + tail - self.margin(ps) > self.best_cost {
                        continue;
                    }
                }
                self.evaluations += 1;
                (pb.stage_cost(&self.cost, t, &pos), tail)
            };
            let Some(c) = c else { continue };
            let pc = partial + c;
            if leaf {
                self.prefix[depth] = m;
                self.states[depth] = xc;
                self.consider(pc);
            } else {
                let lb = pc + tail - self.margin(pc);
                if lb > self.best_cost {
                    continue;
                }
                children[count] = (lb, m, xc, pc);
                count += 1;
            }
        }
        if leaf {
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
            let i = usize::from(m.index() - 1);
            let dup = prefix_free && !self.keeps_attitude[i];
            if self.keeps_attitude[i] {
                self.expand(t, &xc, kin, pc, dup);
            } else {
                let kc = Kinematics::at(&xc);
                self.expand(t, &xc, &kc, pc, dup);
            }
        }
    }
}

/// The last step's gradient and Hessian at `p_k` along a node's three body
/// axes `u_a`, shared by the bounds of all its children.
#[derive(Clone, Copy, Default)]
struct Axes {
    /// `H u_a`.
    hu: [[f64; 3]; 3],
    /// `g . u_a`.
    gu: [f64; 3],
    /// `u_a' H u_a`.
    uhu: [f64; 3],
    /// `u_a' H u_a |e|^2 / 2` at the step length that makes it smallest.
    half_curv: [f64; 3],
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
    s.expand(0, &pb.state, &kin, 0.0, false);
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
