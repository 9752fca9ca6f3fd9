//! Branch and bound over joint schedules (see the crate docs for the bound).

use crate::{plan_cost, Choice, Ctx};
use swarm_model::{distance, position, rot_v, step, within_angle_bounds, Mode, ModeKind, State};

/// Relative margin subtracted from every bound (and allowed between an
/// incremental cost and its from-scratch value): far above the `O(n)`
/// rounding of the sums involved (~1e-14), far below any cost difference
/// the search cares about.
const REL_MARGIN: f64 = 1e-10;

/// Pairs this close to `dlow` (after the worst-case displacement) are
/// bounded with `min_over` rather than the Taylor bound.
const TAYLOR_GUARD: f64 = 1e-9;

/// The bound data of one baseline pair at one stage (`i < j`).
#[derive(Clone, Copy, Default)]
struct PairTerm {
    d: f64,
    /// `V(d)`, `+inf` when the pair violates the constraint.
    v: f64,
    /// Gradient of `V` with respect to `p_i` (Taylor pairs; zero otherwise).
    w: [f64; 3],
    /// Curvature constant `K` (Taylor pairs).
    k: f64,
    /// `V(d) - min V` over `[d - rho, d + rho]` (near pairs).
    nt: f64,
}

#[derive(Clone, Copy)]
struct Kid {
    lb: f64,
    mag: f64,
    stage: f64,
    stage_mag: f64,
    choice: Choice,
    y: State,
}

/// One node of the current DFS path at depth `t` (steps `0..t-1` fixed).
#[derive(Default)]
struct Level {
    /// States at stage `t` (`x_{k+t}`).
    x: Vec<State>,
    /// Modes in force (applied at step `t - 1`).
    modes: Vec<Mode>,
    /// Number of future stages `h - t`.
    fut: usize,
    /// Baseline ("nobody changes again") states, `[s * n + a]`, stage `t + 1 + s`.
    traj: Vec<State>,
    /// Per future stage: sum of finite baseline pair terms, violating pairs,
    /// agents outside the angle bounds.
    bfin: Vec<f64>,
    vtot: Vec<u32>,
    atot: Vec<u32>,
    /// Per stage and agent: finite row sum, violating pairs in the row,
    /// angle bounds satisfied.
    rfin: Vec<f64>,
    viol: Vec<u32>,
    aok: Vec<bool>,
    /// Bound data per stage and agent: row gradient (then its norm), sum of
    /// curvature constants, decrease bound of the near pairs.
    gvec: Vec<[f64; 3]>,
    gnorm: Vec<f64>,
    ksum: Vec<f64>,
    nt: Vec<f64>,
    /// Baseline step length bound of each agent.
    disp: Vec<f64>,
    /// Per agent: the columns of `R_v` at its stage-`t` attitude, its
    /// baseline step displacement (zero unless translating), and the bound
    /// on `||R_v(after one more step) - R_v||` per step.
    cols: Vec<[[f64; 3]; 3]>,
    bvec: Vec<[f64; 3]>,
    arate: Vec<f64>,
    /// Per stage and agent: bound on the first-order decrease per differing step.
    lin: Vec<f64>,
    /// `D(s, j, s + 1)` and `D(s, j, s)` (decrease bounds after `s + 1`,
    /// resp. `s`, differing steps), `[s * n + j]`.
    da: Vec<f64>,
    db: Vec<f64>,
    /// Per stage: indices of the `s + 1` largest `da`, resp. `db`.
    topa: Vec<Vec<usize>>,
    topb: Vec<Vec<usize>>,
    /// Cost of stages `1..t` (incremental) and the magnitude of its terms.
    cost: f64,
    mag: f64,
    kids: Vec<Kid>,
    viol_pairs: Vec<(usize, usize, f64)>,
    /// Pair terms, `[s * P + pair]` with `P = n (n - 1) / 2`, pairs `i < j`
    /// in index order.
    pairs: Vec<PairTerm>,
}

struct Search<'c, 'a> {
    ctx: &'c Ctx<'a>,
    /// Per-step displacement bound `vbar T` with rounding margin.
    vt: f64,
    /// Absolute rounding allowance on positions per step.
    abs_margin: f64,
    g3: f64,
    levels: Vec<Level>,
    path: Vec<Choice>,
    best_j: f64,
    best_sched: Option<Vec<Choice>>,
    best_flat: Vec<State>,
    flat: Vec<State>,
    nodes: u64,
}

/// The least-cost feasible schedule (lexicographically first among equal
/// from-scratch costs), or `None` when there is none; plus nodes visited.
pub(crate) fn branch_and_bound(ctx: &Ctx) -> (Option<Vec<Choice>>, u64) {
    let n = ctx.n;
    let h = ctx.h;
    let step_len = ctx.model.vbar.abs() * ctx.model.dt;
    let pmax = ctx
        .x0
        .iter()
        .flat_map(|x| x[..3].iter())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        + h as f64 * step_len;
    let vt = step_len * (1.0 + 1e-9) + 1e-15 * (1.0 + pmax);
    let g = ctx.cost.dbar - ctx.cost.dlow;
    let mut s = Search {
        ctx,
        vt,
        abs_margin: 1e-9 * step_len + 1e-15 * (1.0 + pmax),
        g3: g * g * g,
        levels: (0..h).map(|_| Level::default()).collect(),
        path: Vec::with_capacity(h),
        best_j: f64::INFINITY,
        best_sched: None,
        best_flat: Vec::new(),
        flat: Vec::with_capacity(n * h),
        nodes: 1,
    };
    // Root.
    {
        let root = &mut s.levels[0];
        root.x = ctx.x0.to_vec();
        root.modes = ctx.prev.to_vec();
        root.fut = h;
        root.traj.clear();
        root.traj.resize(h * n, [0.0; 6]);
        for a in 0..n {
            let mut z = ctx.x0[a];
            for st in 0..h {
                z = step(&z, root.modes[a], &ctx.model);
                root.traj[st * n + a] = z;
            }
        }
        root.cost = 0.0;
        root.mag = 0.0;
    }
    if s.prepare(0) {
        s.dfs(0);
    }
    (s.best_sched, s.nodes)
}

#[inline]
fn translates(m: Mode) -> bool {
    !m.keeps_position()
}

/// Indices of the `k` largest values, largest first (earlier index first among equals).
fn top_k(vals: &[f64], k: usize, out: &mut Vec<usize>) {
    out.clear();
    if k == 0 {
        return;
    }
    for (i, &v) in vals.iter().enumerate() {
        if out.len() == k && v <= vals[out[k - 1]] {
            continue;
        }
        let mut pos = out.len();
        while pos > 0 && vals[out[pos - 1]] < v {
            pos -= 1;
        }
        out.insert(pos, i);
        out.truncate(k);
    }
}

/// Relative-displacement radius used for the pair terms of absolute stage
/// `tau`: any node's plans deviate from its baseline by at most `tau` steps
/// per agent, `2 vbar T` each, so a pair by `4 tau vbar T`.
#[inline]
fn rho(vt: f64, tau: usize) -> f64 {
    4.0 * tau as f64 * vt
}

/// Pair term of two baseline states at absolute stage `tau`.
#[inline]
#[allow(clippy::too_many_arguments)]
fn pair_term_free(
    ctx: &Ctx,
    vt: f64,
    g3: f64,
    (i, j): (usize, usize),
    xi: &State,
    xj: &State,
    tau: usize,
) -> PairTerm {
    let cost = &ctx.cost;
    let (dlow, dbar) = (cost.dlow, cost.dbar);
    let rho = rho(vt, tau);
    let pi = position(xi);
    let pj = position(xj);
    let d = distance(&pi, &pj);
    // Every term of a pair scales with its weight (exactly 1 for eq. 9).
    let w = ctx.weight(i, j);
    let v = w * cost.value(d);
    let mut pt = PairTerm {
        d,
        v,
        ..PairTerm::default()
    };
    if !v.is_finite() {
        pt.v = f64::INFINITY;
        return pt;
    }
    let lo = d - rho;
    if lo > dlow + TAYLOR_GUARD {
        let c = w * cost.derivative(d) / d;
        pt.w = [
            c * (pi[0] - pj[0]),
            c * (pi[1] - pj[1]),
            c * (pi[2] - pj[2]),
        ];
        if lo < dbar {
            let q = lo - dlow;
            pt.k = w * g3 * (dbar - lo) / (q * q * q * lo);
        }
    } else {
        pt.nt = (v - w * cost.min_over(lo, d + rho)).max(0.0);
    }
    pt
}

impl Search<'_, '_> {
    #[inline]
    fn rho(&self, tau: usize) -> f64 {
        rho(self.vt, tau)
    }

    #[inline]
    fn pair_term(&self, ij: (usize, usize), xi: &State, xj: &State, tau: usize) -> PairTerm {
        pair_term_free(self.ctx, self.vt, self.g3, ij, xi, xj, tau)
    }

    /// Decrease bound of one agent's row at a stage for `q` differing steps.
    #[inline]
    fn dbound(&self, lv: &Level, idx: usize, agent: usize, q: usize) -> f64 {
        if q == 0 {
            return 0.0;
        }
        let delta = q as f64 * (self.vt + lv.disp[agent]);
        let d = q as f64 * lv.lin[idx] + lv.ksum[idx] * delta * delta + lv.nt[idx];
        if d.is_nan() {
            f64::INFINITY
        } else {
            d
        }
    }

    /// Pair data and bound data of the baseline of level `t` (whose `x`,
    /// `modes`, `traj`, `fut`, `cost`, `mag` are set). Returns false when the
    /// node is certainly infeasible or its lower bound cannot beat the incumbent.
    fn prepare(&mut self, t: usize) -> bool {
        let ctx = self.ctx;
        let n = ctx.n;
        let np = n * (n - 1) / 2;
        let dlow = ctx.cost.dlow;
        let vt = self.vt;
        let mut lv = std::mem::take(&mut self.levels[t]);
        let fut = lv.fut;
        if t == 0 {
            lv.pairs.clear();
            for s in 0..fut {
                let stage = &lv.traj[s * n..(s + 1) * n];
                for i in 0..n {
                    for j in (i + 1)..n {
                        lv.pairs
                            .push(self.pair_term((i, j), &stage[i], &stage[j], 1 + s));
                    }
                }
            }
        }
        let len = fut * n;
        lv.bfin.clear();
        lv.bfin.resize(fut, 0.0);
        lv.vtot.clear();
        lv.vtot.resize(fut, 0);
        lv.atot.clear();
        lv.atot.resize(fut, 0);
        for v in [
            &mut lv.lin,
            &mut lv.rfin,
            &mut lv.gnorm,
            &mut lv.ksum,
            &mut lv.nt,
            &mut lv.da,
            &mut lv.db,
        ] {
            v.clear();
            v.resize(len, 0.0);
        }
        lv.viol.clear();
        lv.viol.resize(len, 0);
        lv.aok.clear();
        lv.aok.resize(len, true);
        lv.gvec.clear();
        lv.gvec.resize(len, [0.0; 3]);
        lv.disp.clear();
        lv.disp.extend(
            lv.modes
                .iter()
                .map(|&m| if translates(m) { vt } else { 0.0 }),
        );
        lv.cols.clear();
        lv.bvec.clear();
        lv.arate.clear();
        for a in 0..n {
            let x = lv.x[a];
            let r = rot_v(x[3], x[4], x[5]);
            let cols = [0, 1, 2].map(|k| [r[(0, k)], r[(1, k)], r[(2, k)]]);
            let b = match lv.modes[a].kind() {
                ModeKind::Translate { axis, positive } => {
                    let sg = if positive {
                        ctx.model.vbar
                    } else {
                        -ctx.model.vbar
                    };
                    cols[axis].map(|c| ctx.model.dt * (c * sg))
                }
                _ => [0.0; 3],
            };
            // One step changes the Euler angles by T R_w w with |w| = wbar,
            // whose l1 norm is at most T wbar (1 + |tan theta| + 1/cos theta)
            // (the columns of R_w); ||R_v(eta') - R_v(eta)||_2 <= |d eta|_1.
            // Feasible plans keep |theta| <= theta_max after the first step.
            let th = x[4].abs().max(ctx.model.theta_max);
            let cw = if th < 1.5 {
                1.0 + th.tan() + 1.0 / th.cos()
            } else {
                f64::INFINITY
            };
            lv.cols.push(cols);
            lv.bvec.push(b);
            lv.arate
                .push(ctx.model.dt * ctx.model.wbar.abs() * cw * (1.0 + 1e-9));
        }
        lv.topa.resize_with(fut, Vec::new);
        lv.topb.resize_with(fut, Vec::new);
        let mut possible = true;
        for s in 0..fut {
            let base = s * n;
            let pbase = s * np;
            let mut bsum = 0.0;
            lv.viol_pairs.clear();
            let mut idx = pbase;
            for i in 0..n {
                for j in (i + 1)..n {
                    let pt = &lv.pairs[idx];
                    idx += 1;
                    if !pt.v.is_finite() {
                        lv.viol[base + i] += 1;
                        lv.viol[base + j] += 1;
                        lv.vtot[s] += 1;
                        lv.viol_pairs.push((i, j, pt.d));
                        continue;
                    }
                    bsum += pt.v;
                    lv.rfin[base + i] += pt.v;
                    lv.rfin[base + j] += pt.v;
                    let w = pt.w;
                    let gi = &mut lv.gvec[base + i];
                    gi[0] += w[0];
                    gi[1] += w[1];
                    gi[2] += w[2];
                    let gj = &mut lv.gvec[base + j];
                    gj[0] -= w[0];
                    gj[1] -= w[1];
                    gj[2] -= w[2];
                    lv.ksum[base + i] += pt.k;
                    lv.ksum[base + j] += pt.k;
                    lv.nt[base + i] += pt.nt;
                    lv.nt[base + j] += pt.nt;
                }
            }
            lv.bfin[s] = bsum;
            for a in 0..n {
                let g = lv.gvec[base + a];
                let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
                lv.gnorm[base + a] = gn;
                // First-order decrease per differing step (crate docs): the
                // plan's step is 0 or vbar T R_v(att) e_k with
                // ||R_v(att) - R_v(att_t)|| <= s * arate, the baseline's is b.
                let dot = |u: &[f64; 3]| g[0] * u[0] + g[1] * u[1] + g[2] * u[2];
                let best_axis = lv.cols[a].iter().map(|c| dot(c).abs()).fold(0.0, f64::max);
                let fine = (dot(&lv.bvec[a]) + vt * best_axis).max(0.0)
                    + gn * (vt * s as f64 * lv.arate[a] + self.abs_margin + 1e-9 * vt);
                let crude = gn * (vt + lv.disp[a]);
                lv.lin[base + a] = if fine.is_nan() {
                    crude
                } else {
                    fine.min(crude)
                };
                let ok = within_angle_bounds(&lv.traj[base + a], &ctx.model);
                lv.aok[base + a] = ok;
                if !ok {
                    lv.atot[s] += 1;
                }
            }
            // Can the baseline's violations at this stage be repaired by the
            // at most s + 1 agents that may change before it?
            if lv.vtot[s] > 0 || lv.atot[s] > 0 {
                let rho = self.rho(t + 1 + s);
                let mut used = vec![false; n];
                let mut need = 0usize;
                for (u, &ok) in used.iter_mut().zip(&lv.aok[base..base + n]) {
                    if !ok {
                        *u = true;
                        need += 1;
                    }
                }
                for &(i, j, d) in &lv.viol_pairs {
                    if d + rho <= dlow {
                        possible = false;
                    }
                    if !used[i] && !used[j] {
                        used[i] = true;
                        used[j] = true;
                        need += 1;
                    }
                }
                if need > s + 1 {
                    possible = false;
                }
            }
            for a in 0..n {
                lv.da[base + a] = self.dbound(&lv, base + a, a, s + 1);
                lv.db[base + a] = self.dbound(&lv, base + a, a, s);
            }
            let mut ta = std::mem::take(&mut lv.topa[s]);
            let mut tb = std::mem::take(&mut lv.topb[s]);
            top_k(&lv.da[base..base + n], (s + 1).min(n), &mut ta);
            top_k(&lv.db[base..base + n], (s + 1).min(n), &mut tb);
            lv.topa[s] = ta;
            lv.topb[s] = tb;
        }
        // Node lower bound.
        let mut lb = lv.cost;
        let mut mag = lv.mag;
        for s in 0..fut {
            let dec: f64 = lv.topa[s].iter().map(|&j| lv.da[s * n + j]).sum();
            lb += lv.bfin[s] - dec;
            mag += lv.bfin[s] + dec;
        }
        // NaN-safe: a NaN bound never prunes.
        let pruned = lb - REL_MARGIN * mag > self.best_j;
        let ok = possible && !pruned;
        self.levels[t] = lv;
        ok
    }

    fn dfs(&mut self, t: usize) {
        let ctx = self.ctx;
        let n = ctx.n;
        let h = ctx.h;
        let mut kids = std::mem::take(&mut self.levels[t].kids);
        self.children(t, &mut kids);
        kids.sort_by(|a, b| a.lb.total_cmp(&b.lb));
        for kid in &kids {
            if kid.lb - REL_MARGIN * kid.mag > self.best_j {
                continue;
            }
            self.path.push(kid.choice);
            if t + 1 == h {
                self.leaf(kid);
            } else {
                let (vt, g3) = (self.vt, self.g3);
                let (lo, hi) = self.levels.split_at_mut(t + 1);
                let (p, c) = (&lo[t], &mut hi[0]);
                c.x.clear();
                c.x.extend_from_slice(&p.traj[..n]);
                c.modes.clear();
                c.modes.extend_from_slice(&p.modes);
                c.fut = p.fut - 1;
                c.traj.clear();
                c.traj.extend_from_slice(&p.traj[n..]);
                c.cost = p.cost + kid.stage;
                c.mag = p.mag + kid.stage_mag;
                let np = n * (n - 1) / 2;
                c.pairs.clear();
                c.pairs.extend_from_slice(&p.pairs[np..]);
                if let Choice::Switch { agent, mode } = kid.choice {
                    c.x[agent] = kid.y;
                    c.modes[agent] = mode;
                    let mut z = kid.y;
                    for s in 0..c.fut {
                        z = step(&z, mode, &ctx.model);
                        c.traj[s * n + agent] = z;
                    }
                    // Only the pairs of the switching agent change.
                    let tau0 = t + 2;
                    for s in 0..c.fut {
                        let stage = &c.traj[s * n..(s + 1) * n];
                        for j in 0..n {
                            if j == agent {
                                continue;
                            }
                            let (i, jj) = if j < agent { (j, agent) } else { (agent, j) };
                            let idx = s * np + i * n - i * (i + 1) / 2 + (jj - i - 1);
                            c.pairs[idx] = pair_term_free(
                                ctx,
                                vt,
                                g3,
                                (i, jj),
                                &stage[i],
                                &stage[jj],
                                tau0 + s,
                            );
                        }
                    }
                }
                if self.prepare(t + 1) {
                    self.dfs(t + 1);
                }
            }
            self.path.pop();
        }
        self.levels[t].kids = kids;
    }

    /// Evaluate the children of level `t` (whose data are prepared).
    fn children(&mut self, t: usize, kids: &mut Vec<Kid>) {
        let ctx = self.ctx;
        let n = ctx.n;
        let cost = ctx.cost;
        let lv = &self.levels[t];
        let fut = lv.fut;
        kids.clear();
        let bfin0 = lv.bfin[0];
        // Future stages s >= 1 for Keep: others changed at most s steps.
        let mut fut_keep = 0.0;
        let mut mag_keep = 0.0;
        for s in 1..fut {
            let dec: f64 = lv.topb[s].iter().take(s).map(|&j| lv.db[s * n + j]).sum();
            fut_keep += lv.bfin[s] - dec;
            mag_keep += lv.bfin[s] + dec;
        }
        if lv.vtot[0] == 0 && lv.atot[0] == 0 {
            self.nodes += 1;
            kids.push(Kid {
                lb: lv.cost + bfin0 + fut_keep,
                mag: lv.mag + bfin0 + mag_keep,
                stage: bfin0,
                stage_mag: bfin0,
                choice: Choice::Keep,
                y: [0.0; 6],
            });
        }
        let traj0 = &lv.traj[..n];
        for a in 0..n {
            if lv.vtot[0] != lv.viol[a] || lv.atot[0] != u32::from(!lv.aok[a]) {
                continue;
            }
            let mut fut_a = 0.0;
            let mut mag_a = 0.0;
            for s in 1..fut {
                let base = s * n;
                let own = lv.da[base + a];
                let others: f64 = lv.topb[s]
                    .iter()
                    .filter(|&&j| j != a)
                    .take(s)
                    .map(|&j| lv.db[base + j])
                    .sum();
                fut_a += lv.bfin[s] - own - others;
                mag_a += lv.bfin[s] + own + others;
            }
            let quick = lv.cost + bfin0 - lv.da[a] + fut_a;
            let quick_mag = lv.mag + bfin0 + lv.da[a] + mag_a;
            if quick - REL_MARGIN * quick_mag > self.best_j {
                continue;
            }
            let ra = lv.rfin[a];
            for mode in Mode::ALL {
                if mode == lv.modes[a] {
                    continue;
                }
                let y = step(&lv.x[a], mode, &ctx.model);
                if !within_angle_bounds(&y, &ctx.model) {
                    continue;
                }
                self.nodes += 1;
                let py = position(&y);
                let mut rnew = 0.0;
                let mut ok = true;
                for (j, xj) in traj0.iter().enumerate() {
                    if j == a {
                        continue;
                    }
                    let v = ctx.weight(a, j) * cost.value(distance(&py, &position(xj)));
                    if !v.is_finite() {
                        ok = false;
                        break;
                    }
                    rnew += v;
                }
                if !ok {
                    continue;
                }
                let stage = bfin0 - ra + rnew;
                let stage_mag = bfin0 + ra + rnew;
                kids.push(Kid {
                    lb: lv.cost + stage + fut_a,
                    mag: lv.mag + stage_mag + mag_a,
                    stage,
                    stage_mag,
                    choice: Choice::Switch { agent: a, mode },
                    y,
                });
            }
        }
    }

    /// A complete schedule (the path) whose incremental cost is within the
    /// margin of the incumbent: decide it exactly.
    fn leaf(&mut self, kid: &Kid) {
        let n = self.ctx.n;
        let h = self.ctx.h;
        self.flat.clear();
        for lv in &self.levels[1..h] {
            self.flat.extend_from_slice(&lv.x);
        }
        let last = &self.levels[h - 1];
        self.flat.extend_from_slice(&last.traj[..n]);
        if let Choice::Switch { agent, .. } = kid.choice {
            self.flat[(h - 1) * n + agent] = kid.y;
        }
        let same_positions = self.best_sched.is_some()
            && self
                .flat
                .iter()
                .zip(&self.best_flat)
                .all(|(a, b)| (0..3).all(|r| a[r].to_bits() == b[r].to_bits()));
        let (better, j) = if same_positions {
            // Identical positions: identical from-scratch cost.
            (
                self.path < *self.best_sched.as_ref().expect("checked"),
                self.best_j,
            )
        } else {
            let j = plan_cost(self.ctx, &self.flat);
            (
                j < self.best_j
                    || (j == self.best_j
                        && self.best_sched.as_ref().is_none_or(|b| self.path < *b)),
                j,
            )
        };
        if better {
            self.best_j = j;
            self.best_sched = Some(self.path.clone());
            std::mem::swap(&mut self.best_flat, &mut self.flat);
        }
    }
}
