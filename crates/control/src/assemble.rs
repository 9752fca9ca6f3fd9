//! From a swarm's measured state to agent i's [`LocalProblem`] (SPEC §3).
//!
//! The same function serves the single-process simulator and the agent
//! process, which is why their trajectories are bit-identical: a problem
//! depends only on the measured state `x_k` (and previous plans' modes, both
//! in the coordinator's broadcast) and on the plans of the cluster members
//! that solve earlier.

use crate::cluster::{cluster, ranks};
use crate::problem::{FarFieldSummary, LocalProblem, NeighbourTrack, Plan};
use crate::{solve_exhaustive, solve_fast};
use swarm_config::{Config, FarField, LowerIndex, Policy, SolveOrder, SolverKind, Strategy};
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
    /// Far-field weight.
    pub far_weight: f64,
    /// Solve order.
    pub order: SolveOrder,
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
            far_weight: cfg.far_field_weight,
            order: cfg.solve_order,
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
        if self.strategy == Strategy::Dclf {
            return Vec::new();
        }
        self.cluster(view.states, i)
            .into_iter()
            .filter(|&j| view.ranks[j] > view.ranks[i] && !view.failed[j])
            .collect()
    }

    /// Build agent i's problem. `plan_of(j)` gives the predicted positions of
    /// an earlier-solving member's plan for this step.
    pub fn build_problem(
        &self,
        view: &StepView,
        i: usize,
        plan_of: &dyn Fn(usize) -> Option<Vec<[f64; 3]>>,
    ) -> LocalProblem {
        let n = self.horizon;
        let members = self.cluster(view.states, i);
        let held = |j: usize| vec![position(&view.states[j]); n];
        let mut neighbours = Vec::with_capacity(members.len());
        for &j in &members {
            let positions = if self.strategy == Strategy::Dclf || view.failed[j] {
                held(j)
            } else if view.ranks[j] > view.ranks[i] {
                plan_of(j)
                    .filter(|p| p.len() == n)
                    .unwrap_or_else(|| held(j))
            } else {
                match self.lower_index {
                    LowerIndex::Hold => held(j),
                    LowerIndex::ShiftedPlan => self.shifted(view, j).unwrap_or_else(|| held(j)),
                }
            };
            neighbours.push(NeighbourTrack {
                agent: j,
                positions,
            });
        }
        let centre = position(&view.states[i]);
        let far = match self.far_field {
            FarField::None => FarFieldSummary::empty(centre),
            FarField::Held => {
                // Everyone but i and the members (ascending), in index order,
                // without an n-sized buffer per agent and step.
                let mut next_member = members.iter().copied().peekable();
                let far = view.states.iter().enumerate().filter_map(|(j, x)| {
                    while next_member.next_if(|&m| m < j).is_some() {}
                    let member = next_member.next_if_eq(&j).is_some();
                    (j != i && !member).then(|| position(x))
                });
                FarFieldSummary::from_point_values(centre, far, self.dbar, self.far_weight)
            }
        };
        LocalProblem {
            agent: i,
            step: view.step,
            state: view.states[i],
            horizon: n,
            policy: self.policy,
            model: self.model,
            dbar: self.dbar,
            dlow: self.dlow,
            neighbours,
            far,
        }
    }

    /// j's previous plan shifted by one step, then hold, rolled out from x_j(k).
    fn shifted(&self, view: &StepView, j: usize) -> Option<Vec<[f64; 3]>> {
        let prev = &view.previous[j];
        if prev.len() != self.horizon {
            return None;
        }
        let mut x = view.states[j];
        let mut out = Vec::with_capacity(self.horizon);
        for t in 0..self.horizon {
            let m = prev.get(t + 1).copied().unwrap_or(Mode::HOLD);
            x = step(&x, m, &self.model);
            out.push(position(&x));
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
