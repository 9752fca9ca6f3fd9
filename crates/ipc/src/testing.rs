//! Test support shared by the `ipc-echo` stub, the benchmark and the tests.

use crate::msg::*;

/// The plan the `ipc-echo` agent stub answers a broadcast with: everything
/// is a deterministic function of the broadcast and the agent index, so a
/// test can check every reply exactly.
pub fn echo_plan(state: &SwarmStateMsg, agent: usize) -> PlanMsg {
    let me = state.agents[agent];
    let horizon = (state.horizon as usize).min(MAX_HORIZON);
    let mut plan = PlanMsg::ZERO;
    plan.step = state.step;
    plan.agent = agent as u32;
    plan.horizon = horizon as u32;
    plan.status = PLAN_SOLVED;
    let seed = state.step as usize + agent * 7 + me.state[0].abs() as usize;
    for k in 0..horizon {
        plan.modes[k] = ((seed + 3 * k) % swarm_model::MODE_COUNT + 1) as u8;
        for d in 0..6 {
            plan.predicted[k][d] = me.state[d] + (k + 1) as f64;
        }
    }
    plan.state = me.state;
    plan.cost = me.state.iter().sum();
    plan
}

/// The agent entries a test coordinator broadcasts at `step`: agent `i`'s
/// state is `[step, i, step + i, 0.5, -0.5, i / 10]`, its last modes the
/// echo of the previous step.
pub fn test_agents(step: u64, n: usize) -> Vec<AgentStateMsg> {
    (0..n)
        .map(|i| {
            let s = step as f64;
            let f = i as f64;
            let mut last = [0u8; MAX_HORIZON];
            for (k, m) in last.iter_mut().enumerate() {
                *m = ((step as usize + k + i) % swarm_model::MODE_COUNT) as u8;
            }
            AgentStateMsg::new([s, f, s + f, 0.5, -0.5, f / 10.0], last, AGENT_ACTIVE)
        })
        .collect()
}

/// `plan` as a reader sees it once the process with id `pid` wrote it
/// (the ports stamp [`PlanMsg::pid`]).
pub fn stamped(plan: PlanMsg, pid: u32) -> PlanMsg {
    PlanMsg { pid, ..plan }
}
