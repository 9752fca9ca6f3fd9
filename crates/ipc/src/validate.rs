//! Checking what is read from shared memory before it is used.
//!
//! Everything another process wrote is untrusted: a plan is accepted only if
//! its agent id, step, horizon, mode indices, numbers and predicted states
//! are what an honest agent would have sent — in particular the predicted
//! states must be exactly the Euler rollout (eq. 8) of its modes from the
//! measured state the receiver knows. A state broadcast is checked for its
//! swarm size, horizon, command, finite states, flags and wake sets.
//!
//! In every variant, `got` is the value received and `expected` the one
//! required.
#![allow(missing_docs)]

use crate::msg::{
    PlanMsg, SwarmStateMsg, AGENT_ACTIVE, AGENT_FAILED, COMMAND_PLAN, COMMAND_STOP, FLAGS_KNOWN,
    MAX_HORIZON, MAX_OBSTACLES,
};
use swarm_model::{step, Mode, ModelParams, State};

/// Why a plan was rejected.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanDefect {
    /// `agent` is not the publisher's index (or out of range).
    WrongAgent { got: u32, expected: usize },
    /// The plan is for another step.
    WrongStep { got: u64, expected: u64 },
    /// Horizon differs from the run's.
    WrongHorizon { got: u32, expected: usize },
    /// A mode index outside 1..=13, or a used entry past the horizon.
    BadMode { index: usize, value: u8 },
    /// Status other than 0 / 1.
    BadStatus(u8),
    /// A number that must be finite is not (solve time must be >= 0 too).
    NotFinite(&'static str),
    /// The plan starts from a state other than the measured one.
    WrongStartState,
    /// `predicted[t]` is not the rollout of the modes.
    InconsistentPrediction { t: usize },
}

impl std::fmt::Display for PlanDefect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlanDefect::WrongAgent { got, expected } => {
                write!(f, "agent id {got} on agent {expected}'s service")
            }
            PlanDefect::WrongStep { got, expected } => {
                write!(f, "plan for step {got}, expected {expected}")
            }
            PlanDefect::WrongHorizon { got, expected } => {
                write!(f, "horizon {got}, expected {expected}")
            }
            PlanDefect::BadMode { index, value } => write!(f, "mode {value} at position {index}"),
            PlanDefect::BadStatus(s) => write!(f, "status {s}"),
            PlanDefect::NotFinite(w) => write!(f, "{w} not finite"),
            PlanDefect::WrongStartState => write!(f, "plan does not start from the measured state"),
            PlanDefect::InconsistentPrediction { t } => {
                write!(f, "predicted state {t} is not the rollout of the modes")
            }
        }
    }
}

impl std::error::Error for PlanDefect {}

/// Check agent `agent`'s plan for step `step_k` against the measured state
/// `x` of that agent. Returns the decoded modes.
pub fn check_plan(
    p: &PlanMsg,
    agent: usize,
    step_k: u64,
    horizon: usize,
    x: &State,
    model: &ModelParams,
) -> Result<Vec<Mode>, PlanDefect> {
    if p.agent as usize != agent {
        return Err(PlanDefect::WrongAgent {
            got: p.agent,
            expected: agent,
        });
    }
    if p.step != step_k {
        return Err(PlanDefect::WrongStep {
            got: p.step,
            expected: step_k,
        });
    }
    if p.horizon as usize != horizon || horizon == 0 || horizon > MAX_HORIZON {
        return Err(PlanDefect::WrongHorizon {
            got: p.horizon,
            expected: horizon,
        });
    }
    if p.status > 1 {
        return Err(PlanDefect::BadStatus(p.status));
    }
    let mut modes = Vec::with_capacity(horizon);
    for (t, &m) in p.modes.iter().enumerate() {
        if t < horizon {
            modes.push(Mode::new(m).ok_or(PlanDefect::BadMode { index: t, value: m })?);
        } else if m != 0 {
            return Err(PlanDefect::BadMode { index: t, value: m });
        }
    }
    if !(p.solve_time_s.is_finite() && p.solve_time_s >= 0.0) {
        return Err(PlanDefect::NotFinite("solve time"));
    }
    if p.cost.is_nan() {
        return Err(PlanDefect::NotFinite("cost"));
    }
    if !p
        .state
        .iter()
        .chain(p.predicted[..horizon].iter().flatten())
        .all(|v| v.is_finite())
    {
        return Err(PlanDefect::NotFinite("state"));
    }
    if p.state.map(f64::to_bits) != x.map(f64::to_bits) {
        return Err(PlanDefect::WrongStartState);
    }
    let mut s = *x;
    for (t, &m) in modes.iter().enumerate() {
        s = step(&s, m, model);
        if s.map(f64::to_bits) != p.predicted[t].map(f64::to_bits) {
            return Err(PlanDefect::InconsistentPrediction { t });
        }
    }
    Ok(modes)
}

/// Why a state broadcast was rejected.
#[derive(Clone, Debug, PartialEq)]
pub enum StateDefect {
    /// Swarm size differs from the run's.
    WrongSize { got: u32, expected: usize },
    /// Horizon differs.
    WrongHorizon { got: u32, expected: usize },
    /// Unknown command word.
    BadCommand(u32),
    /// An agent's status byte is neither active nor failed.
    BadStatus { agent: usize, value: u8 },
    /// An agent's state is not finite.
    NotFinite { agent: usize },
    /// An agent's flags byte has unknown bits set.
    BadFlags { agent: usize, value: u8 },
    /// An agent's wake set names itself or an agent outside `0..n`.
    BadWake { agent: usize, wakes: usize },
    /// More obstacles than the message holds.
    TooManyObstacles(u32),
    /// An obstacle is not finite or its radius is not positive.
    BadObstacle { obstacle: usize },
}

impl std::fmt::Display for StateDefect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StateDefect::WrongSize { got, expected } => {
                write!(f, "n_agents {got}, expected {expected}")
            }
            StateDefect::WrongHorizon { got, expected } => {
                write!(f, "horizon {got}, expected {expected}")
            }
            StateDefect::BadCommand(c) => write!(f, "command {c}"),
            StateDefect::BadStatus { agent, value } => write!(f, "agent {agent} status {value}"),
            StateDefect::NotFinite { agent } => write!(f, "agent {agent} state not finite"),
            StateDefect::BadFlags { agent, value } => write!(f, "agent {agent} flags {value:#x}"),
            StateDefect::BadWake { agent, wakes } => {
                write!(f, "agent {agent} is told to wake agent {wakes}")
            }
            StateDefect::TooManyObstacles(m) => {
                write!(f, "n_obstacles {m}, at most {MAX_OBSTACLES}")
            }
            StateDefect::BadObstacle { obstacle } => {
                write!(
                    f,
                    "obstacle {obstacle} not finite or without a positive radius"
                )
            }
        }
    }
}

impl std::error::Error for StateDefect {}

/// Check a state broadcast for a run of `n` agents and horizon `horizon`.
pub fn check_state(m: &SwarmStateMsg, n: usize, horizon: usize) -> Result<(), StateDefect> {
    if m.n_agents as usize != n {
        return Err(StateDefect::WrongSize {
            got: m.n_agents,
            expected: n,
        });
    }
    if m.command != COMMAND_STOP && m.horizon as usize != horizon {
        return Err(StateDefect::WrongHorizon {
            got: m.horizon,
            expected: horizon,
        });
    }
    if m.command != COMMAND_PLAN && m.command != COMMAND_STOP {
        return Err(StateDefect::BadCommand(m.command));
    }
    if m.n_obstacles as usize > MAX_OBSTACLES {
        return Err(StateDefect::TooManyObstacles(m.n_obstacles));
    }
    for (j, o) in m.active_obstacles().iter().enumerate() {
        let finite = o.centre.iter().chain(&o.velocity).all(|v| v.is_finite());
        if !(finite && o.radius.is_finite() && o.radius > 0.0) {
            return Err(StateDefect::BadObstacle { obstacle: j });
        }
    }
    for (i, a) in m.agents[..n.min(m.agents.len())].iter().enumerate() {
        if a.status != AGENT_ACTIVE && a.status != AGENT_FAILED {
            return Err(StateDefect::BadStatus {
                agent: i,
                value: a.status,
            });
        }
        if !a.state.iter().all(|v| v.is_finite()) {
            return Err(StateDefect::NotFinite { agent: i });
        }
        if a.flags & !FLAGS_KNOWN != 0 {
            return Err(StateDefect::BadFlags {
                agent: i,
                value: a.flags,
            });
        }
        // Allowed: agents 0..n except i itself (word-wise, no bit loop).
        let bad = a.wake.iter().enumerate().any(|(w, &bits)| {
            let lo = w * 64;
            let valid = if n >= lo + 64 {
                u64::MAX
            } else if n > lo {
                (1u64 << (n - lo)) - 1
            } else {
                0
            };
            let own = if i / 64 == w { 1u64 << (i % 64) } else { 0 };
            bits & !(valid & !own) != 0
        });
        if bad {
            let j = a.wakes().find(|&j| j >= n || j == i).unwrap_or(i);
            return Err(StateDefect::BadWake { agent: i, wakes: j });
        }
    }
    Ok(())
}
