//! From a swarm's measured state to agent i's [`LocalProblem`] (SPEC §3).
//!
//! The same function serves the single-process simulator and the agent
//! process, which is why their trajectories are bit-identical: a problem
//! depends only on the measured state `x_k` (and previous plans' modes, both
//! in the coordinator's broadcast) and on the plans of the cluster members
//! that solve earlier.

use crate::cluster::{cluster, ranks};
use crate::problem::{
    FarFieldSummary, FarMoments, FarWeight, LocalProblem, NeighbourTrack, ObstacleState,
    ObstacleTrack, Plan,
};
use crate::{solve_exhaustive, solve_fast};
use swarm_config::{
    Config, FarField, FarFieldPairs, LowerIndex, Policy, SolveOrder, SolverKind, Strategy,
};
use swarm_model::{position, step, Mode, ModelParams, State};

/// What every agent knows when step k starts.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// Step k.
    pub step: u64,
    /// Measured states of all agents.
    pub states: &'a [State],
    /// Solve-order ranks of all agents (higher solves first).
    pub ranks: &'a [usize],
    /// Agents that failed: they hold still and publish nothing.
    pub failed: &'a [bool],
    /// Each agent's previous plan (applied at k-1), empty when none.
    pub previous: &'a [Vec<Mode>],
}

/// A local controller configured for one run: dSMPC or dCLF.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    /// dSMPC or dCLF (cSMPC lives in its own crate).
    pub strategy: Strategy,
    /// Sequence set.
    pub policy: Policy,
    /// Which solver runs.
    pub solver: SolverKind,
    /// Horizon of the local problem (1 for dCLF).
    pub horizon: usize,
    /// Model parameters.
    pub model: ModelParams,
    /// Reference distance.
    pub dbar: f64,
    /// Distance lower bound.
    pub dlow: f64,
    /// Cluster radius.
    pub r_cl: f64,
    /// Assumption about later-solving members.
    pub lower_index: LowerIndex,
    /// Far-field option.
    pub far_field: FarField,
    /// Far-field weight rule.
    pub far_weight: FarWeight,
    /// Whose weight a far pair carries (`far_field_pairs`).
    pub far_pairs: FarFieldPairs,
    /// Solve order.
    pub order: SolveOrder,
    /// Clearance kept from every obstacle's surface (m).
    pub obstacle_margin: f64,
}

impl Controller {
    /// The controller a validated configuration describes.
    pub fn new(cfg: &Config) -> Controller {
        Controller {
            strategy: cfg.strategy,
            policy: cfg.policy,
            solver: cfg.solver,
            horizon: if cfg.strategy == Strategy::Dclf {
                1
            } else {
                cfg.horizon
            },
            model: model_params(cfg),
            dbar: cfg.dbar,
            dlow: cfg.dlow,
            r_cl: cfg.r_cl,
            lower_index: cfg.lower_index,
            far_field: cfg.far_field,
            far_weight: FarWeight::of(cfg.far_field_norm, cfg.far_field_weight, cfg.far_field_gain),
            far_pairs: cfg.far_field_pairs,
            order: cfg.solve_order,
            obstacle_margin: cfg.obstacle_margin,
        }
    }

    /// Solve-order ranks for a measured state.
    pub fn ranks(&self, states: &[State]) -> Vec<usize> {
        ranks(states, self.order)
    }

    /// Agent i's cluster (eq. 12).
    pub fn cluster(&self, states: &[State], i: usize) -> Vec<usize> {
        cluster(states, i, self.r_cl)
    }

    /// The members of `C_i` whose plan for this step agent i must wait for:
    /// those that solve earlier and have not failed. dCLF exchanges no plans.
    pub fn dependencies(&self, view: &StepView, i: usize) -> Vec<usize> {
        let mut out = Vec::new();
        self.dependencies_into(view, i, &mut out);
        out
    }

    /// [`Self::dependencies`] into `out` (cleared first), reusing its
    /// allocation: an agent process asks every step.
    pub fn dependencies_into(&self, view: &StepView, i: usize, out: &mut Vec<usize>) {
        out.clear();
        if self.strategy == Strategy::Dclf {
            return;
        }
        let pi = position(&view.states[i]);
        out.extend((0..view.states.len()).filter(|&j| {
            j != i
                && view.ranks[j] > view.ranks[i]
                && !view.failed[j]
                && crate::cluster::is_member(&pi, &view.states[j], self.r_cl)
        }));
    }

    /// [`Self::dependencies`] of every agent, each pair's distance taken
    /// once (the coordinator's schedule needs all n sets every step; n
    /// separate calls took n^2 distances).
    pub fn all_dependencies(&self, view: &StepView) -> Vec<Vec<usize>> {
        let n = view.states.len();
        let mut deps: Vec<Vec<usize>> = vec![Vec::new(); n];
        if self.strategy == Strategy::Dclf {
            return deps;
        }
        for i in 0..n {
            let pi = position(&view.states[i]);
            for j in i + 1..n {
                if !crate::cluster::is_member(&pi, &view.states[j], self.r_cl) {
                    continue;
                }
                // Ascending order holds: deps[j] gets every i < j before
                // the outer loop reaches j, deps[i] its j > i in order.
                if view.ranks[j] > view.ranks[i] {
                    if !view.failed[j] {
                        deps[i].push(j);
                    }
                } else if !view.failed[i] {
                    deps[j].push(i);
                }
            }
        }
        deps
    }

    /// Build agent i's problem. `plan_of(j)` gives the predicted positions of
    /// an earlier-solving member's plan for this step.
    pub fn build_problem(
        &self,
        view: &StepView,
        i: usize,
        plan_of: &dyn Fn(usize) -> Option<Vec<[f64; 3]>>,
    ) -> LocalProblem {
        self.build_problem_with(view, i, plan_of, None)
    }

    /// [`Self::build_problem`] with every agent's far-field weight
    /// ([`Self::far_weights`] of `view.states`) computed already, which
    /// `far_field_pairs = symmetric` needs: a caller that builds every
    /// agent's problem (the simulator) computes them once per step instead
    /// of once per agent. `None`: computed here when needed.
    pub fn build_problem_with(
        &self,
        view: &StepView,
        i: usize,
        plan_of: &dyn Fn(usize) -> Option<Vec<[f64; 3]>>,
        far_weights: Option<&[f64]>,
    ) -> LocalProblem {
        let mut pb = LocalProblem {
            agent: i,
            step: view.step,
            state: view.states[i],
            horizon: self.horizon,
            policy: self.policy,
            model: self.model,
            dbar: self.dbar,
            dlow: self.dlow,
            neighbours: Vec::new(),
            far: FarFieldSummary::empty(position(&view.states[i])),
            obstacles: Vec::new(),
        };
        self.fill_problem(
            view,
            i,
            &|j, out| match plan_of(j) {
                Some(p) => {
                    out.extend_from_slice(&p);
                    true
                }
                None => false,
            },
            &mut pb,
            far_weights,
        );
        pb
    }

    /// [`Self::build_problem`] into `pb`, reusing its neighbour tracks'
    /// allocations (an agent process builds one problem per step; fresh
    /// vectors for ~30 members made the allocator a visible share of its
    /// time at n = 150). `plan_of(j, out)` appends the predicted positions
    /// of member j's plan for this step to the empty `out` and says whether
    /// it had one. The result equals [`Self::build_problem`]'s.
    pub fn build_problem_into(
        &self,
        view: &StepView,
        i: usize,
        plan_of: &dyn Fn(usize, &mut Vec<[f64; 3]>) -> bool,
        pb: &mut LocalProblem,
    ) {
        self.fill_problem(view, i, plan_of, pb, None)
    }

    fn fill_problem(
        &self,
        view: &StepView,
        i: usize,
        plan_of: &dyn Fn(usize, &mut Vec<[f64; 3]>) -> bool,
        pb: &mut LocalProblem,
        far_weights: Option<&[f64]>,
    ) {
        let n = self.horizon;
        let centre = position(&view.states[i]);
        // The members (eq. 12), ascending, each in a reused track.
        let mut count = 0;
        for (j, xj) in view.states.iter().enumerate() {
            if j == i || !crate::cluster::is_member(&centre, xj, self.r_cl) {
                continue;
            }
            if count == pb.neighbours.len() {
                pb.neighbours.push(NeighbourTrack {
                    agent: j,
                    positions: Vec::with_capacity(n),
                });
            }
            let track = &mut pb.neighbours[count];
            count += 1;
            track.agent = j;
            let out = &mut track.positions;
            out.clear();
            let filled = if self.strategy == Strategy::Dclf || view.failed[j] {
                false
            } else if view.ranks[j] > view.ranks[i] {
                plan_of(j, out) && out.len() == n
            } else {
                match self.lower_index {
                    LowerIndex::Hold => false,
                    LowerIndex::ShiftedPlan => self.shifted_into(view, j, out),
                }
            };
            if !filled {
                out.clear();
                out.resize(n, position(xj));
            }
        }
        pb.neighbours.truncate(count);
        pb.far = match self.far_field {
            FarField::None => FarFieldSummary::empty(centre),
            FarField::Held => {
                // Everyone but i and the members (ascending), in index order,
                // without an n-sized buffer per agent and step.
                let mut next_member = pb.neighbours.iter().map(|t| t.agent).peekable();
                let far = view.states.iter().enumerate().filter_map(|(j, x)| {
                    while next_member.next_if(|&m| m < j).is_some() {}
                    let member = next_member.next_if_eq(&j).is_some();
                    (j != i && !member).then(|| (j, position(x)))
                });
                match self.far_pairs {
                    FarFieldPairs::Agent => {
                        let (mut f, moments) = FarFieldSummary::with_moments(
                            centre,
                            far.map(|(_, p)| p),
                            self.dbar,
                            self.far_weight,
                        );
                        if self.far_weight.uses_shell() {
                            let ratio = crate::shell::ratio_of(view.states, i);
                            f.weight *= self.far_weight.shell_factor(ratio, &moments, self.dbar);
                        }
                        f
                    }
                    pairs @ (FarFieldPairs::Symmetric | FarFieldPairs::Product) => {
                        // Every agent's w by the same rule from the same
                        // states: the pair's weight is the same number in
                        // i's cost and in j's.
                        let computed;
                        let w = match far_weights {
                            Some(w) => w,
                            None => {
                                computed = self.far_weights(view.states).unwrap_or_default();
                                &computed
                            }
                        };
                        let mean = mean_weight(w);
                        let pairs: Vec<([f64; 3], f64)> = far
                            .map(|(j, p)| (p, pair_weight(pairs, w, mean, i, j)))
                            .collect();
                        FarFieldSummary::from_weighted_point_values(centre, &pairs, self.dbar)
                    }
                }
            }
        };
        pb.agent = i;
        pb.step = view.step;
        pb.state = view.states[i];
        pb.horizon = n;
        pb.policy = self.policy;
        pb.model = self.model;
        pb.dbar = self.dbar;
        pb.dlow = self.dlow;
        pb.obstacles.clear();
    }

    /// Puts the obstacles of step k into `pb` (after [`Self::build_problem`]
    /// or [`Self::build_problem_into`], which leave none): each one's
    /// centre moved at its velocity over the horizon, and its radius plus
    /// `obstacle_margin` as the clearance every predicted position keeps.
    pub fn add_obstacles(&self, pb: &mut LocalProblem, obstacles: &[ObstacleState]) {
        pb.obstacles.clear();
        for o in obstacles {
            let positions = (1..=self.horizon)
                .map(|t| {
                    let s = t as f64 * self.model.dt;
                    [
                        o.centre[0] + o.velocity[0] * s,
                        o.centre[1] + o.velocity[1] * s,
                        o.centre[2] + o.velocity[2] * s,
                    ]
                })
                .collect();
            pb.obstacles.push(ObstacleTrack {
                positions,
                clearance: o.radius + self.obstacle_margin,
            });
        }
    }

    /// [`shifted_into`] with this controller's model and horizon: the
    /// `lower_index = shifted-plan` assumption, and the stand-in for a
    /// member whose plan missed the realtime cut-off (`swarm_ipc::cutoff`).
    pub fn shifted_into(&self, view: &StepView, j: usize, out: &mut Vec<[f64; 3]>) -> bool {
        shifted_into(view, j, &self.model, self.horizon, out)
    }

    /// The far-field weight `w_i` of every agent at a measured state: what
    /// [`Self::build_problem`] puts into agent i's [`FarFieldSummary`]
    /// (`None` without a far field).
    pub fn far_weights(&self, states: &[State]) -> Option<Vec<f64>> {
        if self.far_field == FarField::None {
            return None;
        }
        let n = states.len();
        let mut moments = vec![FarMoments::default(); n];
        for i in 0..n {
            let pi = position(&states[i]);
            for j in i + 1..n {
                if crate::cluster::is_member(&pi, &states[j], self.r_cl) {
                    continue;
                }
                let pj = position(&states[j]);
                let r = [pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]];
                let d = swarm_model::distance(&pi, &pj);
                moments[i].add(r, d);
                moments[j].add(r.map(|v| -v), d);
            }
        }
        let ratios = if self.far_weight.uses_shell() {
            crate::shell::ratios(states)
        } else {
            vec![0.0; n]
        };
        Some(
            moments
                .iter()
                .zip(ratios)
                .map(|(m, ratio)| {
                    self.far_weight.weight(m, self.dbar)
                        * self.far_weight.shell_factor(ratio, m, self.dbar)
                })
                .collect(),
        )
    }

    /// cSMPC's pair weights under `csmpc_far_field = local`, row-major
    /// `n x n`: 1 for the pairs within `r_cl` of each other at this state,
    /// `(w_i + w_j) / 2` for the others ([`Self::far_weights`]), so that the
    /// central cost is half the sum of the agents' local costs (eq. 9 with
    /// the local far field). `None` without a far field.
    pub fn central_pair_weights(&self, states: &[State]) -> Option<Vec<f64>> {
        let w = self.far_weights(states)?;
        let n = states.len();
        let mut out = vec![1.0; n * n];
        for i in 0..n {
            let pi = position(&states[i]);
            for j in i + 1..n {
                if !crate::cluster::is_member(&pi, &states[j], self.r_cl) {
                    let v = 0.5 * (w[i] + w[j]);
                    out[i * n + j] = v;
                    out[j * n + i] = v;
                }
            }
        }
        Some(out)
    }

    /// Solve a problem with the configured solver.
    pub fn solve(&self, pb: &LocalProblem) -> Plan {
        match self.solver {
            SolverKind::Fast => solve_fast(pb),
            SolverKind::Exhaustive => solve_exhaustive(pb),
        }
    }
}

/// j's previous plan (`view.previous[j]`) shifted by one step, then hold,
/// rolled out from x_j(k), appended to the empty `out`; `false` (nothing
/// appended) when j has no previous plan of the full `horizon`. The one
/// roll-out of an assumed trajectory: the `lower_index = shifted-plan`
/// assumption, the imperfect network's `shifted` stand-in, and the stand-in
/// for a member that missed the realtime cut-off — which is what the
/// coordinator applies to an agent without a plan (its previous plan's next
/// mode, the plan shifted with `HOLD` appended).
pub fn shifted_into(
    view: &StepView,
    j: usize,
    model: &ModelParams,
    horizon: usize,
    out: &mut Vec<[f64; 3]>,
) -> bool {
    let prev = &view.previous[j];
    if prev.len() != horizon {
        return false;
    }
    let mut x = view.states[j];
    for t in 0..horizon {
        let m = prev.get(t + 1).copied().unwrap_or(Mode::HOLD);
        x = step(&x, m, model);
        out.push(position(&x));
    }
    true
}

/// Model parameters of a configuration.
pub fn model_params(cfg: &Config) -> ModelParams {
    ModelParams {
        dt: cfg.dt,
        vbar: cfg.vbar,
        wbar: cfg.wbar,
        phi_max: cfg.phi_max,
        theta_max: cfg.theta_max,
        psi_max: cfg.psi_max,
    }
}

/// The mean of every agent's far-field weight (`far_field_pairs = product`
/// divides by it), summed in index order so that every agent gets the same
/// bits.
pub fn mean_weight(w: &[f64]) -> f64 {
    w.iter().sum::<f64>() / w.len().max(1) as f64
}

/// The weight far pair (i, j) carries in agent i's local cost, from every
/// agent's weight `w` ([`Controller::far_weights`]) and their
/// [`mean_weight`] (`docs/decisions.md`, "A packed swarm that travels"):
/// - `agent`: w_i;
/// - `symmetric`: (w_i + w_j) / 2;
/// - `product`: w_i w_j / w̄. Summed over i's far agents this is w_i |F_i|
///   times their mean weight over w̄: about agent i's own pull, but centred
///   on its far agents' centroid weighted by w_j, which makes the pulls of
///   all agents add up to zero.
///
/// The last two are the same bits in i's cost and in j's. A missing weight
/// counts as 0.
pub fn pair_weight(pairs: FarFieldPairs, w: &[f64], mean: f64, i: usize, j: usize) -> f64 {
    let (wi, wj) = (
        w.get(i).copied().unwrap_or(0.0),
        w.get(j).copied().unwrap_or(0.0),
    );
    match pairs {
        FarFieldPairs::Agent => wi,
        FarFieldPairs::Symmetric => 0.5 * (wi + wj),
        // w_i w_j first: the same bits in both costs.
        FarFieldPairs::Product if mean > 0.0 => wi * wj / mean,
        FarFieldPairs::Product => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_config::{Config, FarField, LowerIndex, Strategy};

    /// A random swarm (`crate::testing::random_swarm`) and the rest of a
    /// step-0 view of it: ranks, no previous plans.
    struct RandomSwarm {
        states: Vec<State>,
        failed: Vec<bool>,
        ranks: Vec<usize>,
        previous: Vec<Vec<Mode>>,
    }

    impl RandomSwarm {
        fn new(ctl: &Controller, next: &mut impl FnMut() -> f64, n: usize, side: f64) -> Self {
            let (states, failed) = crate::testing::random_swarm(next, n, side);
            let ranks = ctl.ranks(&states);
            RandomSwarm {
                states,
                failed,
                ranks,
                previous: vec![Vec::new(); n],
            }
        }

        fn view(&self) -> StepView<'_> {
            StepView {
                step: 0,
                states: &self.states,
                ranks: &self.ranks,
                failed: &self.failed,
                previous: &self.previous,
            }
        }
    }

    /// Random swarms, random failures and random member plans (some of the
    /// wrong length): a problem rebuilt in place over the previous agent's
    /// equals a freshly built one, and so do the dependency sets.
    #[test]
    fn problems_rebuilt_in_place_equal_fresh_ones() {
        let mut next = crate::testing::uniform(0x2545f4914f6cdd1d);
        let variants = [
            (Strategy::Dsmpc, LowerIndex::Hold, FarField::Held),
            (Strategy::Dsmpc, LowerIndex::ShiftedPlan, FarField::None),
            (Strategy::Dclf, LowerIndex::Hold, FarField::Held),
        ];
        for (strategy, lower_index, far_field) in variants {
            let cfg = Config {
                strategy,
                lower_index,
                far_field,
                horizon: if strategy == Strategy::Dclf { 1 } else { 3 },
                ..Config::default()
            };
            let ctl = Controller::new(&cfg);
            let h = ctl.horizon;
            let mut reused: Option<LocalProblem> = None;
            let mut deps = vec![99usize; 7];
            for trial in 0..60 {
                let n = 2 + trial % 30;
                let side = 0.5 + 2.5 * next();
                let (states, failed) = crate::testing::random_swarm(&mut next, n, side);
                let previous: Vec<Vec<Mode>> = (0..n)
                    .map(|_| {
                        let len = if next() < 0.7 { h } else { 1 };
                        (0..len)
                            .filter_map(|_| Mode::new(1 + (next() * 12.0) as u8))
                            .collect()
                    })
                    .collect();
                // Member j's plan: none, the wrong length, or a full one.
                let plans: Vec<Option<Vec<[f64; 3]>>> = (0..n)
                    .map(|j| {
                        let r = next();
                        let len = if r < 0.2 { h + 1 } else { h };
                        (r > 0.1).then(|| (0..len).map(|t| [j as f64, t as f64, r]).collect())
                    })
                    .collect();
                let ranks = ctl.ranks(&states);
                let view = StepView {
                    step: trial as u64,
                    states: &states,
                    ranks: &ranks,
                    failed: &failed,
                    previous: &previous,
                };
                for i in 0..n {
                    let fresh = ctl.build_problem(&view, i, &|j| plans[j].clone());
                    let plan_of = |j: usize, out: &mut Vec<[f64; 3]>| match &plans[j] {
                        Some(p) => {
                            out.extend_from_slice(p);
                            true
                        }
                        None => false,
                    };
                    let pb = reused.get_or_insert_with(|| fresh.clone());
                    ctl.build_problem_into(&view, i, &plan_of, pb);
                    assert_eq!(*pb, fresh, "{strategy:?} trial {trial} agent {i}");
                    ctl.dependencies_into(&view, i, &mut deps);
                    let want: Vec<usize> = if strategy == Strategy::Dclf {
                        Vec::new()
                    } else {
                        ctl.cluster(&states, i)
                            .into_iter()
                            .filter(|&j| ranks[j] > ranks[i] && !failed[j])
                            .collect()
                    };
                    assert_eq!(deps, want, "{strategy:?} trial {trial} agent {i}");
                }
                let all = ctl.all_dependencies(&view);
                assert_eq!(all.len(), n);
                for (i, d) in all.iter().enumerate() {
                    ctl.dependencies_into(&view, i, &mut deps);
                    assert_eq!(*d, deps, "{strategy:?} trial {trial} all, agent {i}");
                }
            }
        }
    }

    /// Under `shell`, agent i's weight is `saturated`'s without the core
    /// trap (below 16 far agents kappa is 0, so `saturated`'s own) times
    /// `1 + (u_i / 0.1)^3`, with `u_i` agent i's distance from the
    /// barycentre over the median distance, minus 1 (0 inside it),
    /// computed here by sorting.
    #[test]
    fn shell_weight_is_the_saturated_weight_times_the_shell_factor() {
        use swarm_config::FarFieldNorm;
        let mut next = crate::testing::uniform(0x5e11);
        let rule = |norm| {
            Controller::new(&Config {
                far_field_norm: norm,
                far_field_gain: 0.12,
                ..Config::default()
            })
        };
        let (shell, saturated) = (rule(FarFieldNorm::Shell), rule(FarFieldNorm::Saturated));
        let mut outside = 0;
        for trial in 0..30 {
            let n = 3 + trial % 14;
            let swarm = RandomSwarm::new(&shell, &mut next, n, 4.0);
            let view = swarm.view();
            let p: Vec<[f64; 3]> = swarm.states.iter().map(position).collect();
            let b: Vec<f64> = (0..3)
                .map(|r| p.iter().map(|q| q[r]).sum::<f64>() / n as f64)
                .collect();
            let radius = |q: &[f64; 3]| {
                ((q[0] - b[0]).powi(2) + (q[1] - b[1]).powi(2) + (q[2] - b[2]).powi(2)).sqrt()
            };
            let mut sorted: Vec<f64> = p.iter().map(radius).collect();
            sorted.sort_by(f64::total_cmp);
            let r_med = sorted[n / 2];
            for (i, pi) in p.iter().enumerate() {
                let (a, s) = (
                    shell.build_problem(&view, i, &|_| None).far,
                    saturated.build_problem(&view, i, &|_| None).far,
                );
                if a.count == 0 {
                    continue;
                }
                let u = (radius(pi) / r_med - 1.0).max(0.0);
                outside += usize::from(u > 0.05);
                let want = s.weight * (1.0 + (u / 0.1).powi(3));
                assert!(
                    (a.weight - want).abs() <= 1e-9 * want,
                    "trial {trial} agent {i}: {} vs {want} (u {u})",
                    a.weight
                );
            }
        }
        assert!(outside > 20, "{outside} agents outside the median radius");
    }

    /// Under `shell-floor`, agent i's weight is `shell`'s bit for bit when
    /// its far set's scatter about its centroid (computed here from the
    /// far agents' positions) is at least `|F_i| dbar^2`; below it, the
    /// far-set part is `saturated`'s times scatter / (|F_i| dbar^2), and an
    /// agent inside the median radius has `(r_i / r_med)^3` in place of
    /// the shell factor. Both branches, and both sides of the median, are
    /// exercised.
    #[test]
    fn shell_floor_is_shell_unless_the_far_set_is_tighter_than_a_contact() {
        use swarm_config::FarFieldNorm;
        let mut next = crate::testing::uniform(0xf100_5e11);
        let rule = |norm| {
            Controller::new(&Config {
                far_field_norm: norm,
                far_field_gain: 0.12,
                ..Config::default()
            })
        };
        let floor = rule(FarFieldNorm::ShellFloor);
        let (shell, saturated) = (rule(FarFieldNorm::Shell), rule(FarFieldNorm::Saturated));
        let dbar = Config::default().dbar;
        let (mut wide, mut eased, mut pressed) = (0, 0, 0);
        for trial in 0..60 {
            let n = 3 + trial % 14;
            let side = if trial % 2 == 0 {
                4.0
            } else {
                1.2 + 0.05 * n as f64
            };
            let swarm = RandomSwarm::new(&floor, &mut next, n, side);
            let view = swarm.view();
            let p: Vec<[f64; 3]> = swarm.states.iter().map(position).collect();
            let ratios = crate::shell::ratios(&swarm.states);
            for (i, &u) in ratios.iter().enumerate() {
                let a = floor.build_problem(&view, i, &|_| None).far;
                if a.count < 2 {
                    continue;
                }
                let members = floor.cluster(&swarm.states, i);
                let far: Vec<[f64; 3]> = (0..n)
                    .filter(|&j| j != i && !members.contains(&j))
                    .map(|j| p[j])
                    .collect();
                let k = far.len() as f64;
                let c: Vec<f64> = (0..3)
                    .map(|r| far.iter().map(|q| q[r]).sum::<f64>() / k)
                    .collect();
                let scatter: f64 = far
                    .iter()
                    .map(|q| (0..3).map(|r| (q[r] - c[r]).powi(2)).sum::<f64>())
                    .sum();
                let sh = shell.build_problem(&view, i, &|_| None).far;
                if scatter >= k * dbar * dbar {
                    wide += 1;
                    assert_eq!(
                        a.weight.to_bits(),
                        sh.weight.to_bits(),
                        "trial {trial} agent {i}"
                    );
                    continue;
                }
                let s = saturated.build_problem(&view, i, &|_| None).far;
                let factor = if u < 1.0 {
                    eased += 1;
                    u.powi(3)
                } else {
                    pressed += 1;
                    1.0 + ((u - 1.0) / 0.1).powi(3)
                };
                let want = s.weight * scatter / (k * dbar * dbar) * factor;
                assert!(
                    (a.weight - want).abs() <= 1e-9 * want.abs().max(1e-300),
                    "trial {trial} agent {i}: {} vs {want} (ratio {u}, scatter {scatter})",
                    a.weight
                );
            }
        }
        assert!(
            wide > 20 && eased > 20 && pressed > 10,
            "{wide} {eased} {pressed}"
        );
    }

    /// `far_weights` is, agent by agent, the weight `build_problem` puts
    /// into the far-field summary (bit for bit, under every rule), and the
    /// central pair weights are 1 within r_cl and the mean of the two far
    /// weights beyond.
    #[test]
    fn far_weights_are_the_problems_weights() {
        use swarm_config::FarFieldNorm;
        let mut next = crate::testing::uniform(0x5eed_f00d);
        for norm in FarFieldNorm::ALL.iter().copied() {
            let cfg = Config {
                far_field_norm: norm,
                far_field_gain: 4.0,
                far_field_weight: 0.3,
                ..Config::default()
            };
            let ctl = Controller::new(&cfg);
            for trial in 0..20 {
                let n = 2 + trial % 25;
                let swarm = RandomSwarm::new(&ctl, &mut next, n, 4.0);
                let (states, view) = (&swarm.states, swarm.view());
                let w = ctl.far_weights(states).expect("far field held");
                let pw = ctl.central_pair_weights(states).expect("far field held");
                for i in 0..n {
                    let pb = ctl.build_problem(&view, i, &|_| None);
                    if pb.far.count > 0 {
                        assert_eq!(pb.far.weight.to_bits(), w[i].to_bits(), "{norm} agent {i}");
                    }
                    let members = ctl.cluster(states, i);
                    for j in 0..n {
                        let want = if j == i || members.contains(&j) {
                            1.0
                        } else {
                            0.5 * (w[i] + w[j])
                        };
                        assert_eq!(pw[i * n + j], want, "{norm} pair {i} {j}");
                    }
                }
            }
        }
        let none = Controller::new(&Config {
            far_field: FarField::None,
            ..Config::default()
        });
        assert_eq!(none.far_weights(&[[0.0; 6]; 3]), None);
    }

    /// `symmetric` and `product`: pair (i, j) weighs the same bits in i's
    /// cost as (j, i) in j's, so the far field's pulls add up to zero over
    /// the swarm (with `agent` weights they do not); each agent's summary
    /// is the weighted sum of its far points, whether the caller passes the
    /// weights or the problem computes them.
    #[test]
    fn pair_weights_are_reciprocal_and_the_pulls_cancel() {
        use swarm_config::FarFieldPairs;
        let mut next = crate::testing::uniform(0x9e37_79b9_7f4a_7c15);
        let mut agent_net = 0.0f64;
        for pairs in FarFieldPairs::ALL.iter().copied() {
            let ctl = Controller::new(&Config {
                far_field_pairs: pairs,
                ..Config::default()
            });
            for trial in 0..30 {
                let n = 3 + trial % 40;
                let swarm = RandomSwarm::new(&ctl, &mut next, n, 6.0);
                let (states, view) = (&swarm.states, swarm.view());
                let w = ctl.far_weights(states).expect("far field held");
                let mean = mean_weight(&w);
                let mut net = [0.0f64; 3];
                let mut scale = 0.0f64;
                for i in 0..n {
                    let pi = position(&states[i]);
                    let members = ctl.cluster(states, i);
                    let far: Vec<([f64; 3], f64)> = (0..n)
                        .filter(|&j| j != i && !members.contains(&j))
                        .map(|j| (position(&states[j]), pair_weight(pairs, &w, mean, i, j)))
                        .collect();
                    for &(q, wij) in &far {
                        for r in 0..3 {
                            net[r] += wij * (q[r] - pi[r]);
                            scale = scale.max((wij * (q[r] - pi[r])).abs());
                        }
                    }
                    let pb = ctl.build_problem(&view, i, &|_| None);
                    let with = ctl.build_problem_with(&view, i, &|_| None, Some(&w));
                    assert_eq!(pb, with, "{pairs} trial {trial} agent {i}");
                    if pairs != FarFieldPairs::Agent {
                        let want = FarFieldSummary::from_weighted_point_values(pi, &far, ctl.dbar);
                        assert_eq!(pb.far, want, "{pairs} trial {trial} agent {i}");
                        for j in 0..n {
                            assert_eq!(
                                pair_weight(pairs, &w, mean, i, j).to_bits(),
                                pair_weight(pairs, &w, mean, j, i).to_bits(),
                                "{pairs} pair {i} {j}"
                            );
                        }
                    }
                }
                let net = net.iter().map(|v| v.abs()).fold(0.0, f64::max);
                if pairs == FarFieldPairs::Agent {
                    agent_net = agent_net.max(net / scale.max(1e-300));
                } else {
                    assert!(
                        net <= 1e-9 * scale.max(1.0),
                        "{pairs} trial {trial}: net pull {net}"
                    );
                }
            }
        }
        // Per-agent weights leave a net pull (else the contrast is moot).
        assert!(
            agent_net > 1e-3,
            "agent weights: largest net pull {agent_net}"
        );
    }
}
