//! The transport boundary: everything the coordinator's and the agents'
//! state machines (`swarm_coordinator::Coordinator`, `swarm_agent::Agent`)
//! need from the wire, and nothing else. Three implementations:
//!
//! * iceoryx2 shared memory on one host: [`crate::CoordinatorPorts`] and
//!   [`crate::AgentPorts`] (the default; wake-ups through the run's
//!   [`crate::WakeBoard`]);
//! * Zenoh across hosts: the `swarm-zenoh` crate (the arrival of a message
//!   is its wake-up, so the wake-up methods do nothing there);
//! * in memory, one process: [`crate::memory`] (the state machines' unit
//!   tests, and a whole swarm on threads).
//!
//! Every implementation carries the same `#[repr(C)]` messages of
//! [`crate::msg`], and the state machines validate what they receive with
//! the same code ([`crate::validate`]), whatever carried it.
//!
//! **Contract of a step** (what the state machines rely on): a state
//! broadcast published after an agent said hello reaches that agent (the
//! newest one at least); an agent's plan reaches the coordinator, and every
//! agent subscribed to it, at least as its newest plan; a wake-up may be
//! spurious or lost without harm, because every wait is bounded and every
//! waiter re-checks its data; messages may come from anyone who can reach
//! the transport, which is why they are validated.
//!
//! Which [`TransportKind`] a run uses is chosen on the command line
//! (`--transport`, see [`TransportKind`] and [`ZenohMode`]).

use core::ops::Deref;
use core::time::Duration;

use crate::error::*;
use crate::msg::{AgentStateMsg, Command, ObstacleMsg, PlanMsg, SwarmStateMsg};
use crate::verdict::{Verdict, VerdictOp};
use crate::Wake;

/// Finds the agents whose process died, on a thread beside the clock
/// (`swarm_coordinator::death_watch`): a probe may be slow (iceoryx2's
/// node scan walks every node of the run).
pub type DeathProbe = Box<dyn FnMut() -> Vec<usize> + Send>;

/// What every [`CoordinatorTransport::publish_state`] checks first: a
/// broadcast holds at most [`crate::MAX_AGENTS`] agent entries.
pub fn check_broadcast_agents(agents: &[AgentStateMsg]) -> Result<(), PublishError> {
    if agents.len() > crate::MAX_AGENTS {
        return Err(PublishError::TooManyAgents { len: agents.len() });
    }
    Ok(())
}

/// The obstacles a broadcast carries ([`CoordinatorTransport::set_obstacles`]):
/// the first [`crate::MAX_OBSTACLES`] of `obstacles`.
pub fn carried_obstacles(obstacles: &[ObstacleMsg]) -> &[ObstacleMsg] {
    &obstacles[..obstacles.len().min(crate::MAX_OBSTACLES)]
}

/// What every [`CoordinatorTransport::wake_agents`] checks first (waking no
/// one when it fails): each index is below `n`.
pub fn check_wake_targets(agents: &[usize], n: usize) -> Result<(), NotifyError> {
    match agents.iter().find(|&&a| a >= n) {
        Some(&agent) => Err(NotifyError::InvalidAgent { agent }),
        None => Ok(()),
    }
}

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
    /// Sets the obstacles every following broadcast carries (at most
    /// [`crate::MAX_OBSTACLES`]; none until set).
    fn set_obstacles(&mut self, obstacles: &[ObstacleMsg]);
    /// Sets the plan cut-off ([`crate::cutoff`]) the following broadcasts
    /// carry in [`SwarmStateMsg::cutoff_ns`] (0, the initial value: none).
    fn set_cutoff(&mut self, cutoff_ns: u64);
    /// Wakes every agent; returns how many were reached.
    fn wake_all(&mut self) -> Result<usize, NotifyError>;
    /// Wakes the given agents.
    fn wake_agents(&mut self, agents: &[usize]) -> Result<(), NotifyError>;
    /// Announces how many sinks will report their plans of `step`.
    fn expect_sinks(&mut self, step: u64, sinks: usize);
    /// Announces how many plans of `step` the coordinator waits for (a
    /// transport whose every plan arrival wakes the coordinator may wake it
    /// only once that many are in). Default: nothing to do.
    fn expect_plans(&mut self, step: u64, plans: usize) {
        let _ = (step, plans);
    }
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
    /// How many hellos agent `agent` sent (a restarted agent process says
    /// hello again).
    fn hello_count(&self, agent: usize) -> u32;
    /// Blocks until every agent said hello or `timeout`.
    fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError>;
    /// The agents whose process is known to have died, now. May be slow
    /// (iceoryx2: a scan of every node of the run), so the coordinator asks
    /// only at its liveness checks or through [`Self::death_probe`].
    fn dead_agents(&mut self) -> Vec<usize>;
    /// After a death: frees what the dead process held (iceoryx2: its
    /// stale resources). Default: nothing to do.
    fn clean_dead(&mut self) {}
    /// A probe for [`Self::dead_agents`] that can run on another thread.
    fn death_probe(&self) -> DeathProbe;
    /// True when a death was noticed since the last call, so the
    /// coordinator should look now rather than at its next liveness check
    /// (Zenoh: a liveliness token went away). Default: never.
    fn deaths_noticed(&mut self) -> bool {
        false
    }
    /// Moves into `out` a label (the `rejected_messages` key) for each
    /// message the transport dropped before it reached the coordinator
    /// since the last call (Zenoh: one that failed authentication).
    /// Default: it drops none.
    fn take_rejected(&mut self, out: &mut Vec<String>) {
        let _ = out;
    }
    /// How many cores the spin-wait decision of the wake schedule may
    /// count on (`swarm_control::Schedule::new`); 0 turns spin-waiting off
    /// (across hosts a member's plan takes a network hop, far longer than
    /// a spin).
    fn spin_cores(&self) -> usize {
        std::thread::available_parallelism().map_or(1, |c| c.get())
    }
    /// Agent `agent`'s realtime cut-off verdict for `step` after `op`
    /// ([`crate::verdict`]), where the transport holds verdict words in
    /// memory every process of the run shares (one host); `None` where it
    /// does not (Zenoh: the waiting markers decide, [`crate::cutoff`]).
    /// Default: none.
    fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        let _ = (agent, step, op);
        None
    }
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
    /// The newest queued broadcast, if any, without blocking.
    fn try_state(&mut self) -> Result<Option<Self::State>, ReceiveError>;
    /// Subscribes to agent `j`'s plans (idempotent, cached).
    fn open_plan_reader(&mut self, j: usize) -> Result<(), OpenReaderError>;
    /// Drops the reader of agent `j`'s plan board.
    fn close_plan_reader(&mut self, j: usize) -> bool;
    /// Whether this agent has a reader of agent `j`'s plan board.
    fn has_plan_reader(&self, j: usize) -> bool;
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
    /// False once the transport knows the coordinator is gone (Zenoh: its
    /// liveliness token went away). Default: the transport cannot tell
    /// (iceoryx2: the agent checks the coordinator's pid itself).
    fn coordinator_alive(&mut self) -> bool {
        true
    }
    /// Whether this agent reads the coordinator's CLOCK_MONOTONIC (same
    /// host), so that the broadcast's cut-off compares with its own clock
    /// directly; otherwise it maps its clock by the broadcast's arrival
    /// ([`crate::cutoff::ClockMap::from_receipt`]). Default: shared.
    fn shares_clock(&self) -> bool {
        true
    }
    /// Agent `agent`'s realtime cut-off verdict for `step` after `op`
    /// ([`crate::verdict`]), where the transport holds verdict words in
    /// memory every process of the run shares (one host); `None` where it
    /// does not (Zenoh: the waiting markers decide, [`crate::cutoff`]).
    /// Default: none.
    fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        let _ = (agent, step, op);
        None
    }
}

/// Which transport a run's processes talk over (`--transport`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TransportKind {
    /// iceoryx2 shared memory: every process on one host (the default).
    #[default]
    Iceoryx2,
    /// Zenoh over TCP: processes on one or several hosts.
    Zenoh,
}

impl TransportKind {
    /// The command-line spelling.
    pub const fn as_str(self) -> &'static str {
        match self {
            TransportKind::Iceoryx2 => "iceoryx2",
            TransportKind::Zenoh => "zenoh",
        }
    }
}

impl core::fmt::Display for TransportKind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for TransportKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iceoryx2" => Ok(TransportKind::Iceoryx2),
            "zenoh" => Ok(TransportKind::Zenoh),
            _ => Err(format!(
                "invalid transport {s:?}: expected iceoryx2 or zenoh"
            )),
        }
    }
}

/// How a process joins the Zenoh network (`--zenoh-mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    /// A Zenoh peer: connects to its `--zenoh-connect` endpoints and to
    /// the peers it learns of from them (agents in peer mode form a mesh
    /// and send plans to each other directly).
    Peer,
    /// A Zenoh client: talks only through the peer or router it connects
    /// to (agents in client mode reach each other through the coordinator).
    Client,
}

impl ZenohMode {
    /// The command-line spelling.
    pub const fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
        }
    }
}

impl core::fmt::Display for ZenohMode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl core::str::FromStr for ZenohMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "peer" => Ok(ZenohMode::Peer),
            "client" => Ok(ZenohMode::Client),
            _ => Err(format!("invalid Zenoh mode {s:?}: expected peer or client")),
        }
    }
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
    fn set_obstacles(&mut self, obstacles: &[ObstacleMsg]) {
        crate::CoordinatorPorts::set_obstacles(self, obstacles)
    }
    fn set_cutoff(&mut self, cutoff_ns: u64) {
        crate::CoordinatorPorts::set_cutoff(self, cutoff_ns)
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
    fn hello_count(&self, agent: usize) -> u32 {
        crate::CoordinatorPorts::hello_count(self, agent)
    }
    fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), HelloError> {
        crate::CoordinatorPorts::wait_for_agents(self, timeout)
    }
    /// Dead whatever killed it: an agent with a dead node (SIGKILL, a
    /// crash) or with none at all (it exited cleanly, e.g. on SIGTERM,
    /// dropping its node: it once stalled the step as "no plan").
    fn dead_agents(&mut self) -> Vec<usize> {
        let n = crate::CoordinatorPorts::n(self);
        self.namespace()
            .agents_without_live_node(n)
            .unwrap_or_default()
    }
    fn clean_dead(&mut self) {
        self.namespace().cleanup();
    }
    fn death_probe(&self) -> DeathProbe {
        let ns = self.namespace().clone();
        let n = crate::CoordinatorPorts::n(self);
        Box::new(move || ns.agents_without_live_node(n).unwrap_or_default())
    }
    fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        crate::CoordinatorPorts::verdict(self, agent, step, op)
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
    fn try_state(&mut self) -> Result<Option<Self::State>, ReceiveError> {
        crate::AgentPorts::try_state(self)
    }
    fn open_plan_reader(&mut self, j: usize) -> Result<(), OpenReaderError> {
        crate::AgentPorts::open_plan_reader(self, j)
    }
    fn close_plan_reader(&mut self, j: usize) -> bool {
        crate::AgentPorts::close_plan_reader(self, j)
    }
    fn has_plan_reader(&self, j: usize) -> bool {
        crate::AgentPorts::has_plan_reader(self, j)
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
    fn verdict(&self, agent: usize, step: u64, op: VerdictOp) -> Option<Verdict> {
        crate::AgentPorts::verdict(self, agent, step, op)
    }
}

/// The transport flags every process of a run takes (`swarm run`,
/// `swarm-coordinator`, `swarm-agent`): the same spelling everywhere, so
/// that a process started by hand on another host is given what `swarm
/// run` would have given it.
#[derive(clap::Args, Debug, Clone, Default, PartialEq, Eq)]
pub struct TransportArgs {
    /// The transport: iceoryx2 (shared memory, every process on this host;
    /// the default) or zenoh (TCP, one or several hosts).
    #[arg(long, default_value_t = TransportKind::Iceoryx2)]
    pub transport: TransportKind,
    /// Zenoh: an endpoint to listen on, e.g. `tcp/0.0.0.0:7447`
    /// (repeatable).
    #[arg(long = "zenoh-listen", value_name = "ENDPOINT")]
    pub zenoh_listen: Vec<String>,
    /// Zenoh: an endpoint to connect to, e.g. `tcp/192.168.1.10:7447`
    /// (repeatable).
    #[arg(long = "zenoh-connect", value_name = "ENDPOINT")]
    pub zenoh_connect: Vec<String>,
    /// Zenoh: peer or client (the coordinator's default: peer; an agent's:
    /// client, reaching the others through the coordinator).
    #[arg(long = "zenoh-mode", value_name = "MODE")]
    pub zenoh_mode: Option<ZenohMode>,
    /// Zenoh: the run's key file (32 hex digits; the same file on every
    /// host). Every message is authenticated with it; a message without a
    /// valid tag is dropped.
    #[arg(long = "zenoh-key-file", value_name = "FILE")]
    pub zenoh_key_file: Option<std::path::PathBuf>,
}

/// Whether `e` is a TCP endpoint `tcp/HOST:PORT` (HOST a name, an IPv4
/// address or a bracketed IPv6 address; the only transport built in).
pub fn is_tcp_endpoint(e: &str) -> bool {
    let Some(rest) = e.strip_prefix("tcp/") else {
        return false;
    };
    let Some((host, port)) = rest.rsplit_once(':') else {
        return false;
    };
    let host_ok = if let Some(inner) = host.strip_prefix('[') {
        inner
            .strip_suffix(']')
            .is_some_and(|h| h.parse::<std::net::Ipv6Addr>().is_ok())
    } else {
        !host.is_empty()
            && host
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'.' || b == b'-')
    };
    host_ok && port.parse::<u16>().is_ok()
}

impl TransportArgs {
    /// Zenoh flags with another transport are refused, and endpoints that
    /// are not `tcp/HOST:PORT` (naming the flag and the value).
    pub fn check(&self) -> Result<(), String> {
        if self.transport == TransportKind::Zenoh {
            for (flag, list) in [
                ("--zenoh-listen", &self.zenoh_listen),
                ("--zenoh-connect", &self.zenoh_connect),
            ] {
                if let Some(bad) = list.iter().find(|e| !is_tcp_endpoint(e)) {
                    return Err(format!(
                        "invalid {flag} {bad:?}: expected a TCP endpoint tcp/HOST:PORT, e.g. tcp/192.168.1.10:7447"
                    ));
                }
            }
            return Ok(());
        }
        let given = [
            ("--zenoh-listen", !self.zenoh_listen.is_empty()),
            ("--zenoh-connect", !self.zenoh_connect.is_empty()),
            ("--zenoh-mode", self.zenoh_mode.is_some()),
            ("--zenoh-key-file", self.zenoh_key_file.is_some()),
        ];
        match given.iter().find(|(_, g)| *g) {
            Some((flag, _)) => Err(format!(
                "invalid {flag}: it needs --transport zenoh (the transport is {})",
                self.transport
            )),
            None => Ok(()),
        }
    }

    /// The flags as command-line arguments (what a launcher passes on).
    pub fn to_args(&self) -> Vec<String> {
        let mut a = vec!["--transport".to_string(), self.transport.to_string()];
        for e in &self.zenoh_listen {
            a.push("--zenoh-listen".into());
            a.push(e.clone());
        }
        for e in &self.zenoh_connect {
            a.push("--zenoh-connect".into());
            a.push(e.clone());
        }
        if let Some(m) = self.zenoh_mode {
            a.push("--zenoh-mode".into());
            a.push(m.to_string());
        }
        if let Some(f) = &self.zenoh_key_file {
            a.push("--zenoh-key-file".into());
            a.push(f.display().to_string());
        }
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_misplaced_flags_are_refused_by_name() {
        for good in ["tcp/127.0.0.1:7447", "tcp/host-b.lan:0", "tcp/[::1]:7447"] {
            assert!(is_tcp_endpoint(good), "{good}");
        }
        for bad in [
            "127.0.0.1:7447",
            "udp/1.2.3.4:5",
            "tcp/:5",
            "tcp/a:99999",
            "tcp/[x]:1",
            "tcp/a b:1",
        ] {
            assert!(!is_tcp_endpoint(bad), "{bad}");
        }
        let mut a = TransportArgs {
            zenoh_listen: vec!["tcp/127.0.0.1:1".into()],
            ..TransportArgs::default()
        };
        assert!(a.check().unwrap_err().contains("--zenoh-listen"));
        a.transport = TransportKind::Zenoh;
        a.check().unwrap();
        a.zenoh_connect = vec!["nonsense".into()];
        let e = a.check().unwrap_err();
        assert!(
            e.contains("--zenoh-connect") && e.contains("nonsense"),
            "{e}"
        );
        let round: Vec<String> = a.to_args();
        assert_eq!(round[..2], ["--transport".to_string(), "zenoh".to_string()]);
    }
}
