//! Metrics recording for a run (SPEC §4), shared by `swarm sim` and the
//! coordinator so that both report the same numbers the same way.

use std::collections::{BTreeMap, VecDeque};
use std::path::Path;
use swarm_clf::PairCost;
use swarm_config::Config;
use swarm_metrics::{mu_delta, nn_distance_median, packing_reference, PackingReference, TimeStats};
use swarm_model::{position, Mode, State};
use swarm_output::{Fault, MetricsRow, MissRow, RunDir, RunDirError, Summary};

/// Per-state figures computed in one pass over the pairs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateMetrics {
    /// Aggregation index (eq. 18).
    pub mu_a: f64,
    /// Packing density (eq. 19).
    pub mu_p: f64,
    /// Swarm cost V (eq. 6).
    pub cost_v: f64,
    /// Smallest pair distance.
    pub min_distance: f64,
}

/// mu_a, mu_p, V and the minimum distance of one swarm state.
pub fn state_metrics(states: &[State], cost: &PairCost) -> StateMetrics {
    let pos: Vec<[f64; 3]> = states.iter().map(|s| [s[0], s[1], s[2]]).collect();
    let mut v = 0.0;
    let mut md = f64::INFINITY;
    for i in 0..pos.len() {
        for j in (i + 1)..pos.len() {
            let d = swarm_model::distance(&pos[i], &pos[j]);
            md = md.min(d);
            v += cost.value(d);
        }
    }
    StateMetrics {
        mu_a: swarm_metrics::mu_a(&pos, cost.dbar),
        mu_p: swarm_metrics::mu_p(&pos, cost.dbar),
        cost_v: v,
        min_distance: md,
    }
}

/// Accumulates a run's record and writes its directory.
pub struct Recorder {
    cfg: Config,
    clock: String,
    n: usize,
    cost: PairCost,
    reference: Option<PackingReference>,
    dir: Option<RunDir>,
    solve_samples: Vec<f64>,
    last_v: VecDeque<f64>,
    mu_p_sum: f64,
    mu_delta_sum: f64,
    recorded: u64,
    min_distance: f64,
    collisions: u64,
    /// Obstacle collisions and the smallest clearance (only with obstacles).
    obstacle_collisions: u64,
    min_clearance: f64,
    obstacle_buf: Vec<swarm_control::ObstacleState>,
    infeasible: u64,
    deadline_misses: u64,
    /// Realtime: one row per deadline miss (`misses.csv`).
    misses: Vec<MissRow>,
    /// Realtime: each step's critical path (s), see [`Self::add_step_path`].
    step_paths: Vec<f64>,
    degraded: u64,
    faults: Vec<Fault>,
    rejected: BTreeMap<String, u64>,
    time_to_aggregate: Option<f64>,
    last: Option<StateMetrics>,
    last_positions: Vec<[f64; 3]>,
    /// The barycentre at 60% of the configured run ([`DRIFT_FROM`]).
    drift_from: Option<[f64; 3]>,
    last_barycentre: [f64; 3],
    steps: u64,
}

/// `barycentre_drift_m` is measured from this fraction of the configured
/// run to its end: a packed swarm should stay where it gathered.
pub const DRIFT_FROM: f64 = 0.6;

impl Recorder {
    /// Start recording at `x_0`; `out` is the run directory, into which the
    /// trajectory streams step by step (None: metrics and summary only).
    pub fn new(
        cfg: &Config,
        clock: &str,
        initial: &[State],
        out: Option<&Path>,
    ) -> Result<Recorder, RunDirError> {
        let dir = match out {
            Some(p) => {
                let mut d = RunDir::create(p)?;
                d.start_trajectory(initial.len(), cfg.dt)
                    .map_err(|e| RunDirError::Io(d.partial_dir().to_path_buf(), e))?;
                Some(d)
            }
            None => None,
        };
        let mut r = Recorder {
            cfg: cfg.clone(),
            clock: clock.to_string(),
            n: initial.len(),
            cost: PairCost::new(cfg.dbar, cfg.dlow),
            reference: packing_reference(initial.len()),
            dir,
            solve_samples: Vec::new(),
            last_v: VecDeque::new(),
            mu_p_sum: 0.0,
            mu_delta_sum: 0.0,
            recorded: 0,
            min_distance: f64::INFINITY,
            collisions: 0,
            obstacle_collisions: 0,
            min_clearance: f64::INFINITY,
            obstacle_buf: Vec::new(),
            infeasible: 0,
            deadline_misses: 0,
            misses: Vec::new(),
            step_paths: Vec::new(),
            degraded: 0,
            faults: Vec::new(),
            rejected: BTreeMap::new(),
            time_to_aggregate: None,
            last: None,
            last_positions: Vec::new(),
            drift_from: None,
            last_barycentre: [0.0; 3],
            steps: 0,
        };
        // Reserve the whole run up front: growing this by doubling copies tens
        // of megabytes mid-run (at n = 150), a hiccup a realtime clock feels.
        // (The trajectory itself streams to the run directory.)
        let steps = cfg.steps() as usize;
        let n = initial.len();
        r.solve_samples.reserve_exact(steps * n);
        if clock == "realtime" {
            r.step_paths.reserve_exact(steps);
        }
        r.observe(0, initial, None)
            .map_err(|e| RunDirError::Io(out.unwrap_or(Path::new(".")).to_path_buf(), e))?;
        Ok(r)
    }

    /// Where the run's files are being written (for problem dumps).
    pub fn partial_dir(&self) -> Option<&Path> {
        self.dir.as_ref().map(|d| d.partial_dir())
    }

    fn observe(
        &mut self,
        k: u64,
        states: &[State],
        solve_times: Option<&[f64]>,
    ) -> std::io::Result<()> {
        let m = state_metrics(states, &self.cost);
        self.last_barycentre = swarm_control::cluster::barycentre(states);
        if k == (DRIFT_FROM * self.cfg.steps() as f64).round() as u64 {
            self.drift_from = Some(self.last_barycentre);
        }
        if let Some(dir) = &mut self.dir {
            dir.trajectory_states(states)?;
        }
        self.min_distance = self.min_distance.min(m.min_distance);
        if m.min_distance <= self.cfg.dlow {
            self.collisions += 1;
        }
        if !self.cfg.obstacles.is_empty() {
            crate::obstacles::obstacles_at(&self.cfg, k, &mut self.obstacle_buf);
            let mut clearance = f64::INFINITY;
            for o in &self.obstacle_buf {
                for x in states {
                    let c = swarm_model::distance(&position(x), &o.centre) - o.radius;
                    clearance = clearance.min(c);
                }
            }
            self.min_clearance = self.min_clearance.min(clearance);
            if clearance <= 0.5 * self.cfg.dlow {
                self.obstacle_collisions += 1;
            }
        }
        self.mu_p_sum += m.mu_p;
        if let Some(r) = &self.reference {
            self.mu_delta_sum += mu_delta(m.mu_p, r.density);
        }
        self.recorded += 1;
        if self.time_to_aggregate.is_none() && m.mu_a >= 1.0 {
            self.time_to_aggregate = Some(k as f64 * self.cfg.dt);
        }
        self.last_v.push_back(m.cost_v);
        if self.last_v.len() > self.cfg.horizon {
            self.last_v.pop_front();
        }
        let (mean, max) = match solve_times {
            Some(t) if !t.is_empty() => {
                let v: Vec<f64> = t.iter().copied().filter(|x| x.is_finite()).collect();
                if v.is_empty() {
                    (None, None)
                } else {
                    (
                        Some(v.iter().sum::<f64>() / v.len() as f64),
                        Some(v.iter().copied().fold(0.0, f64::max)),
                    )
                }
            }
            _ => (None, None),
        };
        self.last = Some(m);
        self.last_positions.clear();
        self.last_positions.extend(states.iter().map(position));
        if let Some(dir) = &mut self.dir {
            dir.metrics_row(&MetricsRow {
                step: k,
                time_s: k as f64 * self.cfg.dt,
                mu_a: m.mu_a,
                mu_p: m.mu_p,
                cost_v: m.cost_v,
                min_distance_m: m.min_distance,
                solve_time_mean_s: mean,
                solve_time_max_s: max,
            })?;
        }
        Ok(())
    }

    /// Record step k: the modes applied, each agent's solve time (NaN where
    /// none; cSMPC passes the one central time in `central_time`), and the
    /// resulting state `x_{k+1}`.
    pub fn record_step(
        &mut self,
        k: u64,
        applied: &[Mode],
        solve_times: &[f64],
        central_time: Option<f64>,
        next: &[State],
    ) -> std::io::Result<()> {
        let modes = applied.iter().map(|m| m.index());
        match central_time {
            Some(t) => {
                self.solve_samples.push(t);
                if let Some(dir) = &mut self.dir {
                    dir.trajectory_step(modes, std::iter::repeat_n(t as f32, self.n))?;
                }
            }
            None => {
                self.solve_samples
                    .extend(solve_times.iter().copied().filter(|t| t.is_finite()));
                if let Some(dir) = &mut self.dir {
                    dir.trajectory_step(modes, solve_times.iter().map(|&t| t as f32))?;
                }
            }
        }
        self.steps = k + 1;
        let times: Vec<f64> = match central_time {
            Some(t) => vec![t],
            None => solve_times.to_vec(),
        };
        self.observe(k + 1, next, Some(&times))
    }

    /// Count infeasible solves.
    pub fn add_infeasible(&mut self, count: u64) {
        self.infeasible += count;
    }

    /// Count deadline misses (realtime clock).
    pub fn add_deadline_misses(&mut self, count: u64) {
        self.deadline_misses += count;
    }

    /// Records one deadline miss for `misses.csv` (kept in memory and
    /// written when the run finishes; realtime clock).
    pub fn add_miss(&mut self, row: MissRow) {
        self.misses.push(row);
    }

    /// Realtime: one step's critical path, the stamp of its last counted
    /// plan after the step's start (s).
    pub fn add_step_path(&mut self, seconds: f64) {
        if seconds.is_finite() {
            self.step_paths.push(seconds);
        }
    }

    /// The recorded miss of `agent` at `step`, to complete when its late
    /// plan shows up (newest first: a late plan comes a few steps on).
    pub fn miss_mut(&mut self, step: u64, agent: usize) -> Option<&mut MissRow> {
        self.misses
            .iter_mut()
            .rev()
            .take_while(|r| r.step >= step)
            .find(|r| r.step == step && r.agent == agent)
    }

    /// The misses recorded so far.
    pub fn misses(&self) -> &[MissRow] {
        &self.misses
    }

    /// Record an agent fault.
    pub fn add_fault(&mut self, fault: Fault) {
        self.faults.push(fault);
    }

    /// Count plans made without some member's plan (the agent could not
    /// read it: held still instead), see `PlanMsg::unread`.
    pub fn add_degraded(&mut self, count: u64) {
        self.degraded += count;
    }

    /// Count a rejected message from `source`.
    pub fn add_rejected(&mut self, source: &str) {
        *self.rejected.entry(source.to_string()).or_default() += 1;
    }

    /// The summary as it stands.
    pub fn summary(&self, wall_time_s: f64) -> Summary {
        let last = self.last.unwrap_or(StateMetrics {
            mu_a: 0.0,
            mu_p: 0.0,
            cost_v: 0.0,
            min_distance: f64::INFINITY,
        });
        let mut samples = self.solve_samples.clone();
        let st = TimeStats::of(&mut samples);
        let paths = TimeStats::of(&mut self.step_paths.clone());
        let opt = self.reference.as_ref().map(|r| r.density);
        let source = match &self.reference {
            Some(r) => format!("{}: {}", r.provenance.as_str(), r.source),
            None => "none: no reference for this n".to_string(),
        };
        let recorded = self.recorded.max(1) as f64;
        Summary {
            n_agents: self.n,
            seed: self.cfg.seed,
            strategy: self.cfg.strategy.to_string(),
            policy: self.cfg.policy.to_string(),
            solver: self.cfg.solver.to_string(),
            clock: self.clock.clone(),
            steps: self.steps,
            duration_s: self.steps as f64 * self.cfg.dt,
            mu_a: last.mu_a,
            mu_p: last.mu_p,
            mu_p_opt: opt,
            mu_p_opt_source: source,
            mu_delta: opt.map(|o| mu_delta(last.mu_p, o)),
            mu_p_time_mean: self.mu_p_sum / recorded,
            mu_delta_time_mean: opt.map(|_| self.mu_delta_sum / recorded),
            time_to_aggregate_s: self.time_to_aggregate,
            cost_j: self.last_v.iter().sum(),
            solve_time_mean_s: st.mean,
            solve_time_p50_s: st.p50,
            solve_time_p99_s: st.p99,
            solve_time_max_s: st.max,
            solves: st.count,
            min_distance_m: self.min_distance,
            nn_distance_median_m: nn_distance_median(&self.last_positions),
            barycentre_drift_m: self
                .drift_from
                .map(|b| swarm_model::distance(&b, &self.last_barycentre)),
            collisions: self.collisions,
            infeasible_solves: self.infeasible,
            deadline_misses: self.deadline_misses,
            deadline_misses_by_agent: self.misses.iter().fold(BTreeMap::new(), |mut m, r| {
                *m.entry(r.agent).or_default() += 1;
                m
            }),
            critical_path_p99_s: paths.count.gt(&0).then_some(paths.p99),
            critical_path_max_s: paths.count.gt(&0).then_some(paths.max),
            degraded_plans: self.degraded,
            obstacle_collisions: (!self.cfg.obstacles.is_empty())
                .then_some(self.obstacle_collisions),
            min_obstacle_clearance_m: (!self.cfg.obstacles.is_empty())
                .then_some(self.min_clearance),
            faults: self.faults.clone(),
            rejected_messages: self.rejected.clone(),
            wall_time_s,
            wall_time_per_step_s: wall_time_s / self.steps.max(1) as f64,
            config: serde_json::to_value(&self.cfg).unwrap_or(serde_json::Value::Null),
        }
    }

    /// Write the run directory (if any) and return the summary.
    pub fn finish(self, wall_time_s: f64, final_states: &[State]) -> Result<Summary, RunDirError> {
        let summary = self.summary(wall_time_s);
        if let Some(dir) = self.dir {
            // The realtime run's miss report (`docs/debugging.md`).
            if self.clock == "realtime" {
                dir.write_misses(&self.misses)
                    .map_err(|e| RunDirError::Io(dir.partial_dir().to_path_buf(), e))?;
            }
            dir.finish(&summary, final_states, &self.cfg.to_toml_string())?;
        }
        Ok(summary)
    }

    /// Abandon the run directory (failure or interruption).
    pub fn abandon(self) {
        if let Some(d) = self.dir {
            d.abandon();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run that ends in a collision has an infinite cost J, which JSON
    /// writes as `null`; its summary must still read back (experiments read
    /// every run's summary: one such run failed a whole study).
    #[test]
    fn a_summary_with_an_infinite_cost_reads_back() {
        let cfg = Config {
            agents: 2,
            ..Config::default()
        };
        let touching = [[0.0; 6], [0.0; 6]];
        let rec = Recorder::new(&cfg, "lockstep", &touching, None).unwrap();
        let s = rec.summary(0.0);
        assert!(s.cost_j.is_infinite());
        let json = serde_json::to_string(&s).unwrap();
        assert!(json.contains("\"cost_j\":null"), "{json}");
        let back: Summary = serde_json::from_str(&json).unwrap();
        assert_eq!(back.cost_j, f64::INFINITY);
        // One agent: no pair, an infinite smallest distance.
        let alone = Config {
            agents: 1,
            ..Config::default()
        };
        let rec = Recorder::new(&alone, "lockstep", &[[0.0; 6]], None).unwrap();
        let json = serde_json::to_string(&rec.summary(0.0)).unwrap();
        let back: Summary = serde_json::from_str(&json).unwrap();
        assert_eq!(back.min_distance_m, f64::INFINITY);
    }
}
