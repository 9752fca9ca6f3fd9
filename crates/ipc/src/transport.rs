//! The transport boundary. Controller and clock code should depend on these
//! two traits only; [`crate::CoordinatorPorts`] and [`crate::AgentPorts`]
//! are the iceoryx2 implementations, and another transport (e.g. Zenoh for
//! multi-host runs) can implement them beside it. Every method has the same
//! contract as the inherent method of the same name on the iceoryx2 types.

use core::ops::Deref;
use core::time::Duration;

use crate::error::*;
use crate::msg::{AgentStateMsg, Command, PlanMsg, SwarmStateMsg};
use crate::Wake;

/// The coordinator's side of the transport.
pub trait CoordinatorTransport {
    /// Number of agents of the run.
    fn n(&self) -> usize;
    /// Publishes the state broadcast of `step` (see [`crate::CoordinatorPorts::publish_state`]).
    fn publish_state(
        &mut self,
        step: u64,
        horizon: u32,
        command: Command,
        agents: &[AgentStateMsg],
    ) -> Result<(), PublishError>;
    /// Wakes every agent; returns how many were reached.
    fn wake_all(&mut self) -> Result<usize, NotifyError>;
    /// Wakes the given agents.
    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError>;
    /// Announces how many sinks will report their plans of `step`.
    fn expect_sinks(&mut self, step: u64, sinks: usize);
    /// Blocks until woken or `timeout`.
    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError>;
    /// Appends every plan received since the last call to `out`.
    fn drain_plans(&mut self, out: &mut Vec<PlanMsg>) -> Result<usize, ReceiveError>;
    /// Moves the ids of the agents that woke the coordinator into `out`.
    fn take_woken(&mut self, out: &mut Vec<usize>);
    /// Appends the plans received from the given agents to `out`.
    fn drain_plans_of(
        &mut self,
        agents: &[usize],
        out: &mut Vec<PlanMsg>,
    ) -> Result<usize, ReceiveError>;
    /// Number of agents that said hello.
    fn attached_agents(&self) -> usize;
    /// Blocks until every agent said hello or `timeout`.
    fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError>;
}

/// An agent's side of the transport.
pub trait AgentTransport {
    /// A received state broadcast (borrowed or owned, transport's choice).
    type State: Deref<Target = SwarmStateMsg>;
    /// This agent's index.
    fn agent(&self) -> usize;
    /// Number of agents of the run.
    fn n(&self) -> usize;
    /// Waits for the next broadcast, returning the newest queued one.
    fn wait_state(&mut self, timeout: Duration) -> Result<Option<Self::State>, WaitError>;
    /// Subscribes to agent `j`'s plans (idempotent, cached).
    fn subscribe_plans_of(&mut self, j: usize) -> Result<(), SubscribeError>;
    /// Drops the subscription to agent `j`'s plans.
    fn unsubscribe(&mut self, j: usize) -> bool;
    /// The newest plan received from agent `j`.
    fn latest_plan(&mut self, j: usize) -> Result<Option<PlanMsg>, ReceiveError>;
    /// Publishes this agent's plan.
    fn publish_plan(&mut self, plan: &PlanMsg) -> Result<(), PublishError>;
    /// Wakes the given agents.
    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError>;
    /// Wakes the coordinator.
    fn wake_coordinator(&mut self) -> Result<(), NotifyError>;
    /// Reports this sink's plan of `step`; wakes the coordinator if last.
    fn wake_coordinator_after(&mut self, step: u64) -> Result<(), NotifyError>;
    /// Blocks until woken or `timeout`.
    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError>;
}

impl CoordinatorTransport for crate::CoordinatorPorts {
    fn n(&self) -> usize {
        crate::CoordinatorPorts::n(self)
    }
    fn publish_state(
        &mut self,
        step: u64,
        horizon: u32,
        command: Command,
        agents: &[AgentStateMsg],
    ) -> Result<(), PublishError> {
        crate::CoordinatorPorts::publish_state(self, step, horizon, command, agents)
    }
    fn wake_all(&mut self) -> Result<usize, NotifyError> {
        crate::CoordinatorPorts::wake_all(self)
    }
    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        crate::CoordinatorPorts::wake_agents(self, agents)
    }
    fn expect_sinks(&mut self, step: u64, sinks: usize) {
        crate::CoordinatorPorts::expect_sinks(self, step, sinks)
    }
    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        crate::CoordinatorPorts::wait_woken(self, timeout)
    }
    fn drain_plans(&mut self, out: &mut Vec<PlanMsg>) -> Result<usize, ReceiveError> {
        crate::CoordinatorPorts::drain_plans(self, out)
    }
    fn take_woken(&mut self, out: &mut Vec<usize>) {
        crate::CoordinatorPorts::take_woken(self, out)
    }
    fn drain_plans_of(
        &mut self,
        agents: &[usize],
        out: &mut Vec<PlanMsg>,
    ) -> Result<usize, ReceiveError> {
        crate::CoordinatorPorts::drain_plans_of(self, agents, out)
    }
    fn attached_agents(&self) -> usize {
        crate::CoordinatorPorts::attached_agents(self)
    }
    fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError> {
        crate::CoordinatorPorts::wait_for_agents(self, timeout)
    }
}

impl AgentTransport for crate::AgentPorts {
    type State = crate::StateSample;
    fn agent(&self) -> usize {
        crate::AgentPorts::agent(self)
    }
    fn n(&self) -> usize {
        crate::AgentPorts::n(self)
    }
    fn wait_state(&mut self, timeout: Duration) -> Result<Option<Self::State>, WaitError> {
        crate::AgentPorts::wait_state(self, timeout)
    }
    fn subscribe_plans_of(&mut self, j: usize) -> Result<(), SubscribeError> {
        crate::AgentPorts::subscribe_plans_of(self, j)
    }
    fn unsubscribe(&mut self, j: usize) -> bool {
        crate::AgentPorts::unsubscribe(self, j)
    }
    fn latest_plan(&mut self, j: usize) -> Result<Option<PlanMsg>, ReceiveError> {
        crate::AgentPorts::latest_plan(self, j)
    }
    fn publish_plan(&mut self, plan: &PlanMsg) -> Result<(), PublishError> {
        crate::AgentPorts::publish_plan(self, plan)
    }
    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError> {
        crate::AgentPorts::wake_agents(self, agents)
    }
    fn wake_coordinator(&mut self) -> Result<(), NotifyError> {
        crate::AgentPorts::wake_coordinator(self)
    }
    fn wake_coordinator_after(&mut self, step: u64) -> Result<(), NotifyError> {
        crate::AgentPorts::wake_coordinator_after(self, step)
    }
    fn wait_woken(&mut self, timeout: Duration) -> Result<Wake, WaitError> {
        crate::AgentPorts::wait_woken(self, timeout)
    }
}
