//! The single-process reference simulation: the very same solver code as the
//! agents, run in one loop in the sequential order of Fig. 2.

use crate::init::initial_states;
use crate::perturb::Truth;
use std::time::Instant;
use swarm_clf::{PairCost, SolveStatus};
use swarm_config::{Config, CsmpcFarField, FarFieldPairs, Obstacle, Strategy};
use swarm_control::cluster::solve_sequence;
use swarm_control::{
    model_params, Controller, Delivered, LocalProblem, Network, ObstacleState, Plan, StepView,
};
use swarm_csmpc::{CentralError, CentralProblem};
use swarm_model::{Mode, ModelParams, State};

/// What one step's planning produced.
#[derive(Clone, Debug)]
pub struct StepOutcome {
    /// Every agent's plan (only `modes[0]` is applied).
    pub plans: Vec<Plan>,
    /// Wall time of each agent's solve (s); NaN for cSMPC.
    pub solve_times: Vec<f64>,
    /// Wall time of the central solve (cSMPC only).
    pub central_time: Option<f64>,
    /// Number of infeasible-fallback solves.
    pub infeasible: u64,
}

/// The swarm's true state and the controller flying it.
pub struct Simulation {
    strategy: Strategy,
    ctl: Controller,
    model: ModelParams,
    horizon: usize,
    cost: PairCost,
    csmpc_far_field: CsmpcFarField,
    /// The true states.
    states: Vec<State>,
    /// The measured states the step's plans start from.
    measured: Vec<State>,
    truth: Truth,
    previous: Vec<Vec<Mode>>,
    /// The imperfect network (None: perfect), the plans it delivered, and
    /// the previous plans it makes of them (`swarm_control::network`).
    net: Option<(Network, Delivered)>,
    net_previous: Vec<Vec<Mode>>,
    /// The obstacles as configured, and where they are at this step.
    obstacle_specs: Vec<Obstacle>,
    obstacles: Vec<ObstacleState>,
    dt: f64,
    applied: Vec<Mode>,
    failed: Vec<bool>,
    step: u64,
}

impl Simulation {
    /// Start at the configuration's initial condition.
    pub fn new(cfg: &Config) -> Simulation {
        let states = initial_states(cfg);
        let n = states.len();
        let truth = Truth::new(cfg);
        let mut measured = Vec::with_capacity(n);
        truth.measure(&states, 0, &mut measured);
        Simulation {
            strategy: cfg.strategy,
            ctl: Controller::new(cfg),
            model: model_params(cfg),
            horizon: cfg.horizon,
            cost: PairCost::new(cfg.dbar, cfg.dlow),
            csmpc_far_field: cfg.csmpc_far_field,
            states,
            measured,
            truth,
            previous: vec![Vec::new(); n],
            net: Network::new(cfg).map(|net| {
                let h = Controller::new(cfg).horizon;
                (net, Delivered::new(net, n, h))
            }),
            net_previous: vec![Vec::new(); n],
            obstacle_specs: cfg.obstacles.clone(),
            obstacles: cfg
                .obstacles
                .iter()
                .map(|o| crate::obstacles::obstacle_at(o, 0.0))
                .collect(),
            dt: cfg.dt,
            applied: vec![Mode::HOLD; n],
            failed: vec![false; n],
            step: 0,
        }
    }

    /// The true state `x_k`.
    pub fn states(&self) -> &[State] {
        &self.states
    }

    /// The measured state the agents plan step k from (the true state
    /// without measurement noise).
    pub fn measured(&self) -> &[State] {
        &self.measured
    }

    /// Current step k.
    pub fn step_index(&self) -> u64 {
        self.step
    }

    /// Plan step k for every agent. `observe(problem, plan)` sees each local
    /// problem and its plan (used for problem dumps).
    pub fn plan(
        &self,
        observe: &mut dyn FnMut(&LocalProblem, &Plan),
    ) -> Result<StepOutcome, CentralError> {
        let n = self.states.len();
        if self.strategy == Strategy::Csmpc {
            let weights = match self.csmpc_far_field {
                CsmpcFarField::Eq9 => None,
                CsmpcFarField::Local => self.ctl.central_pair_weights(&self.measured),
            };
            let p = CentralProblem {
                pair_weights: weights.as_deref(),
                states: &self.measured,
                prev_modes: &self.applied,
                horizon: self.horizon,
                model: self.model,
                cost: self.cost,
            };
            let t0 = Instant::now();
            let c = swarm_csmpc::solve(&p)?;
            let dt = t0.elapsed().as_secs_f64();
            let infeasible = u64::from(c.status == SolveStatus::InfeasibleFallback);
            let plans = (0..n)
                .map(|i| Plan {
                    modes: c.modes[i].clone(),
                    predicted: c.predicted[i].clone(),
                    cost: c.cost,
                    status: c.status,
                    min_distance: f64::NAN,
                })
                .collect();
            return Ok(StepOutcome {
                plans,
                solve_times: vec![f64::NAN; n],
                central_time: Some(dt),
                infeasible,
            });
        }
        let ranks = self.ctl.ranks(&self.measured);
        let view = StepView {
            step: self.step,
            states: &self.measured,
            ranks: &ranks,
            failed: &self.failed,
            previous: if self.net.is_some() {
                &self.net_previous
            } else {
                &self.previous
            },
        };
        let net = self.net.as_ref().map(|(n, _)| n);
        let mut plans: Vec<Option<Plan>> = vec![None; n];
        let mut times = vec![f64::NAN; n];
        let mut infeasible = 0;
        // Pair weights need every agent's weight: once per step.
        let far_weights = match self.ctl.far_pairs {
            FarFieldPairs::Symmetric | FarFieldPairs::Product => {
                self.ctl.far_weights(&self.measured)
            }
            FarFieldPairs::Agent => None,
        };
        for i in solve_sequence(&ranks) {
            let pb = self.ctl.build_problem_with(
                &view,
                i,
                &|j| match net {
                    // A plan the network delays or loses is not used.
                    Some(net) if !net.on_time(j, self.step) => {
                        let mut out = Vec::new();
                        net.stand_in(&view, j, &self.ctl.model, self.ctl.horizon, &mut out)
                            .then_some(out)
                    }
                    _ => plans[j].as_ref().map(Plan::positions),
                },
                far_weights.as_deref(),
            );
            let mut pb = pb;
            if !self.obstacles.is_empty() {
                self.ctl.add_obstacles(&mut pb, &self.obstacles);
            }
            let t0 = Instant::now();
            let plan = self.ctl.solve(&pb);
            times[i] = t0.elapsed().as_secs_f64();
            if plan.status == SolveStatus::InfeasibleFallback {
                infeasible += 1;
                tracing::warn!(
                    agent = i,
                    step = self.step,
                    "no feasible sequence: applying the max-min-distance fallback"
                );
            }
            observe(&pb, &plan);
            plans[i] = Some(plan);
        }
        let plans = plans
            .into_iter()
            .map(|p| p.unwrap_or_else(|| hold_plan(self.horizon)))
            .collect();
        Ok(StepOutcome {
            plans,
            solve_times: times,
            central_time: None,
            infeasible,
        })
    }

    /// Apply every plan's first mode to the true state (eq. 8, plus the
    /// disturbance: [`Truth::advance`]) and advance to k+1.
    pub fn apply(&mut self, outcome: &StepOutcome) -> Vec<Mode> {
        let first: Vec<Mode> = outcome
            .plans
            .iter()
            .map(|p| p.modes.first().copied().unwrap_or(Mode::HOLD))
            .collect();
        self.truth.advance(&mut self.states, &first, self.step);
        self.previous = outcome.plans.iter().map(|p| p.modes.clone()).collect();
        self.applied = first.clone();
        if let Some((_, delivered)) = self.net.as_mut() {
            for (i, p) in outcome.plans.iter().enumerate() {
                delivered.record(i, self.step, &p.modes);
            }
            delivered.previous_all(self.step + 1, &mut self.net_previous);
        }
        self.step += 1;
        let t = self.step as f64 * self.dt;
        for (o, spec) in self.obstacles.iter_mut().zip(&self.obstacle_specs) {
            *o = crate::obstacles::obstacle_at(spec, t);
        }
        self.truth
            .measure(&self.states, self.step, &mut self.measured);
        first
    }
}

/// A plan that holds still (used for agents with no plan).
pub fn hold_plan(horizon: usize) -> Plan {
    Plan {
        modes: vec![Mode::HOLD; horizon],
        predicted: Vec::new(),
        cost: f64::NAN,
        status: SolveStatus::Solved,
        min_distance: f64::NAN,
    }
}
