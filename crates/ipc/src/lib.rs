//! # swarm-ipc — the swarm's iceoryx2 transport
//!
//! One coordinator process and `n` agent processes (1 ≤ n ≤ 256) talk over
//! iceoryx2 0.10 shared memory, zero-copy, inside a per-run namespace
//! ([`RunNamespace`]: its own `global.prefix` and root path, passed as an
//! explicit `Config` to every node). The coordinator **creates and sizes**
//! every service before any agent starts ([`CoordinatorPorts::create`]);
//! agents only **open** them ([`AgentPorts::open`]).
//!
//! One step `k`: the coordinator publishes the state broadcast, which also
//! carries the step's wake schedule, and wakes the agents that wait for no
//! one (level 0 of the dependency graph); agent `i` waits for the plans of
//! the members of its cluster that solve earlier, solves, publishes its
//! plan, and wakes the agents of its entry's `wake` set directly (the
//! members due right after it) — and the coordinator only if its entry's
//! `flags` say so (no member waits for it). The coordinator drains the plans
//! of the agents that woke it and of everyone they waited for. One wake-up
//! per dependency level, agent to agent: the coordinator is off the chain.
//! Plans travel on the cluster graph only (an agent reads the plans of the
//! neighbours it chooses), never all-to-all.
//!
//! ## Services
//!
//! | service | pattern | payload type name | publisher / writer | subscribers / readers |
//! |---|---|---|---|---|
//! | `swarm/state` | publish-subscribe | `swarm::SwarmStateMsg` | coordinator (max 1) | every agent (max n + 2) |
//! | `swarm/plan/{i}` | blackboard, keys `0u64..8` (slots) | `swarm::PlanMsg` | agent `i` (one writer) | coordinator + neighbours of `i` (max n + 2) |
//!
//! Every service admits `n + 3` nodes (all processes of the run plus two
//! observers such as `iox2 service subscribe` or a Python reader; the `+ 2`
//! everywhere is that observer slack). `swarm/state`: safe overflow on (a
//! slow reader loses its oldest samples), subscriber buffer 2, history 1.
//! `swarm/plan/{i}`: a blackboard holds agent `i`'s newest plan only, in
//! the highest slot (key) ever written ([`PLAN_SLOTS`]: a process restarted
//! after a SIGKILL writes the next slot); every slot starts as
//! [`PlanMsg::ZERO`] (`pid` 0: not written yet). A plan is
//! written once however many read it (a publisher delivers to every
//! subscriber's queue: 9-13x the cost at 30 readers, `cargo run --release
//! -p swarm-ipc --example plan_board_cost`). See [`Sizing`].
//!
//! **Wake-ups** do not go through iceoryx2 events but through the run's
//! [`WakeBoard`], one shared-memory segment `/dev/shm/<prefix>wake_board`
//! the coordinator creates with its services: agents in groups of 32 per
//! futex word, so the coordinator wakes every first-level agent of a step
//! with at most `ceil(n / 32)` system calls, and an agent reaches any
//! member without a port per member; the coordinator learns from a bit per
//! agent who woke it (see [`wake_board`] for the layout and protocol).

//! **Hello.** No separate service: once its ports exist an agent writes a
//! [`PlanMsg`] with `step = u64::MAX` ([`HELLO_STEP`]), all other fields
//! zero except `agent` and `pid`, into its own `swarm/plan/{i}`, and wakes
//! the coordinator. [`CoordinatorPorts::wait_for_agents`] waits for all `n`.
//! Every plan carries its writer's `pid`: a new pid (hello or plan) is a
//! restarted agent process ([`CoordinatorPorts::hello_count`]).
//!
//! ## Payload types
//!
//! All `#[repr(C)]`, little-endian (host order), no implicit padding.
//!
//! | type | iceoryx2 type name | size | align |
//! |---|---|---|---|
//! | `AgentStateMsg` | `swarm::AgentStateMsg` | 96 | 8 |
//! | `SwarmStateMsg` | `swarm::SwarmStateMsg` | 25120 | 8 |
//! | `ObstacleMsg` | `swarm::ObstacleMsg` | 64 | 8 |
//! | `PlanMsg` | `swarm::PlanMsg` | 504 | 8 |
//!
//! ## Fields
//!
//! | type | field | Rust type | offset | size | meaning |
//! |---|---|---|---|---|---|
//! | `AgentStateMsg` | `state` | `[f64; 6]` | 0 | 48 | measured state `[px, py, pz, phi, theta, psi]` |
//! | `AgentStateMsg` | `last_modes` | `[u8; 8]` | 48 | 8 | previous plan's mode sequence, 0 = none |
//! | `AgentStateMsg` | `status` | `u8` | 56 | 1 | 0 active, 1 failed |
//! | `AgentStateMsg` | `flags` | `u8` | 57 | 1 | bit 0: wake the coordinator after publishing; bit 1: spin-wait (serial stretch) |
//! | `AgentStateMsg` | `_pad` | `[u8; 6]` | 58 | 6 | zero |
//! | `AgentStateMsg` | `wake` | `[u64; 4]` | 64 | 32 | agents to wake after publishing (bit j = agent j) |
//! | `SwarmStateMsg` | `step` | `u64` | 0 | 8 | step index k |
//! | `SwarmStateMsg` | `n_agents` | `u32` | 8 | 4 | number of agents n |
//! | `SwarmStateMsg` | `horizon` | `u32` | 12 | 4 | prediction horizon N |
//! | `SwarmStateMsg` | `command` | `u32` | 16 | 4 | 0 plan this step, 1 stop |
//! | `SwarmStateMsg` | `n_obstacles` | `u32` | 20 | 4 | number of obstacles m (0 = none) |
//! | `SwarmStateMsg` | `cutoff_ns` | `u64` | 24 | 8 | realtime plan cut-off of step k, CLOCK_MONOTONIC ns; 0 = none |
//! | `SwarmStateMsg` | `agents` | `[AgentStateMsg; 256]` | 32 | 24576 | entry i = agent i; entries ≥ n zero |
//! | `SwarmStateMsg` | `obstacles` | `[ObstacleMsg; 8]` | 24608 | 512 | obstacle j at step k; entries ≥ m zero |
//! | `ObstacleMsg` | `centre` | `[f64; 3]` | 0 | 24 | centre, m |
//! | `ObstacleMsg` | `velocity` | `[f64; 3]` | 24 | 24 | velocity of the centre, m/s |
//! | `ObstacleMsg` | `radius` | `f64` | 48 | 8 | radius, m (> 0) |
//! | `ObstacleMsg` | `_pad` | `u64` | 56 | 8 | zero |
//! | `PlanMsg` | `step` | `u64` | 0 | 8 | step k planned for (`u64::MAX` = hello) |
//! | `PlanMsg` | `agent` | `u32` | 8 | 4 | planning agent i |
//! | `PlanMsg` | `horizon` | `u32` | 12 | 4 | meaningful entries of `modes` / `predicted` |
//! | `PlanMsg` | `status` | `u8` | 16 | 1 | 0 solved, 1 infeasible fallback, 2 waiting marker (no plan) |
//! | `PlanMsg` | `modes` | `[u8; 8]` | 17 | 8 | planned mode sequence, 0 = none |
//! | `PlanMsg` | `unread` | `u8` | 25 | 1 | cluster members whose plan the agent could not read (no connection: held still instead), saturating |
//! | `PlanMsg` | `_pad` | `[u8; 2]` | 26 | 2 | zero |
//! | `PlanMsg` | `pid` | `u32` | 28 | 4 | process id of the writer; 0 = not written yet |
//! | `PlanMsg` | `solve_time_s` | `f64` | 32 | 8 | wall time of the local solve, s |
//! | `PlanMsg` | `cost` | `f64` | 40 | 8 | optimal local cost |
//! | `PlanMsg` | `state` | `[f64; 6]` | 48 | 48 | measured state the plan starts from |
//! | `PlanMsg` | `predicted` | `[[f64; 6]; 8]` | 96 | 384 | predicted states x(k+1)..x(k+N) |
//! | `PlanMsg` | `published_ns` | `u64` | 480 | 8 | CLOCK_MONOTONIC ns right before publishing (coordinator's time base); 0 = not stamped |
//! | `PlanMsg` | `woken_ns` | `u64` | 488 | 8 | same clock: when the agent received the step's broadcast; 0 = not stamped |
//! | `PlanMsg` | `released_ns` | `u64` | 496 | 8 | same clock: when the agent published its waiting marker for this step; 0 = none |
//!
//! (A unit test checks both tables against `size_of`/`align_of`/`offset_of!`
//! and the type names, so this documentation cannot drift.)
//!
//! ## Behaviour worth knowing
//!
//! * A new reader of a plan blackboard sees the current plan at once. A
//!   new subscriber of `swarm/state` receives every broadcast sent after it
//!   was created; the history (the broadcast sent before) is handed over
//!   only when the publisher next sends or refreshes its connections, which
//!   the coordinator does at most every 5 ms while it waits.
//! * Every port uses [`SwarmService`], iceoryx2's plain `ipc::Service`, so
//!   the iceoryx2 CLI and Python bindings read `swarm/state` and list every
//!   service. The run creates no event services: wake-ups go through the
//!   [`WakeBoard`].
//! * Waits block in the wake board's futex, in slices of at most 100 ms; no busy polling
//!   (except the agents' bounded spin on serial stretches).
//! * Signals: see [`signal`]. After the ports exist, SIGINT/SIGTERM no
//!   longer kill the process; every wait returns [`WaitError::Interrupt`] /
//!   [`WaitError::TerminationRequest`] instead (sticky), so loops exit and
//!   `Drop` cleans up.
//! * A SIGKILLed process leaves its files; its plan writer still counts
//!   against the limit of 1 until cleaned up: [`RunNamespace::cleanup`] (any process
//!   of the namespace). The namespace's `Config` turns iceoryx2's automatic
//!   cleanup on every node creation/destruction off (O(n²) at start-up, and
//!   racy while many nodes are being created); instead
//!   [`CoordinatorPorts::create`] cleans before creating, and
//!   [`AgentPorts::open`] cleans and retries when its slot is held by a dead
//!   predecessor, so a SIGKILLed agent can simply be restarted.
//!   [`RunNamespace::remove_files`] removes a finished run's files.
//! * Root path on `/tmp` (ext4 here) makes iceoryx2's unconditional `fsync`
//!   of every static config file dominate set-up: creating the services for
//!   n = 50 took ~1.1 s vs ~32 ms on tmpfs, a new plan subscription ~15 ms vs
//!   ~2.4 ms. [`RunNamespace::with_base`] with
//!   [`namespace::FAST_ROOT_BASE`] puts it on `/dev/shm`. Steady-state
//!   step costs are the same either way.
//! * Large runs need more file descriptors: [`raise_fd_limit`].

#![warn(missing_docs)]

mod agent;
mod common;
mod coordinator;
pub mod cutoff;
pub mod error;
mod fd;
/// The iceoryx2 service variant of every port of a run: plain
/// `ipc::Service`, the one the iceoryx2 CLI and Python bindings use.
/// (Until the [`WakeBoard`] replaced the run's event services it was a
/// variant with a futex event wake-up.)
pub type SwarmService = iceoryx2::service::ipc::Service;
pub mod memory;
pub mod msg;
pub mod namespace;
pub mod private_file;
pub mod services;
pub mod signal;
pub mod testing;
pub mod transport;
pub mod validate;
pub mod verdict;
pub mod wake_board;
pub mod woken;

pub use agent::{AgentPorts, StateSample};
pub use common::Wake;
pub use coordinator::CoordinatorPorts;
pub use error::{
    CreateError, HelloError, NotifyError, OpenError, OpenReaderError, PublishError, ReceiveError,
    WaitError,
};
pub use fd::{check_fd_budget, coordinator_fd_need, fd_hard_limit, fd_limit, raise_fd_limit};
pub use msg::*;
pub use namespace::{CleanupReport, NamespaceError, RemoveError, RunNamespace};
pub use services::{plan_service, Sizing, PLAN_SLOTS, STATE_SERVICE, WAKE_BOARD};
pub use transport::{
    carried_obstacles, check_broadcast_agents, check_wake_targets, AgentTransport,
    CoordinatorTransport, DeathProbe, TransportArgs, TransportKind, ZenohMode,
};
pub use wake_board::WakeBoard;
pub use woken::WokenSet;

/// Silences iceoryx2's own console log below `Fatal` (it prints whole
/// internal structs: ~300 KB of them when a descriptor limit is hit),
/// unless `IOX2_LOG_LEVEL` asks for more: every failure reaches the caller
/// as an error value, which the process reports itself. Call it first in
/// every process of a run.
pub fn quiet_iceoryx2_log() {
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Fatal);
}

/// Logging of every binary (`swarm`, `swarm-agent`, `swarm-coordinator`)
/// to stderr at `level`, which `RUST_LOG` overrides; `targets` prefixes
/// each line with its module. In colour only on a terminal, so that the
/// files of `--log-dir` stay plain text.
pub fn init_logging(level: &str, targets: bool) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(targets)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
}

#[cfg(test)]
mod layout_tests {
    use super::*;
    use std::collections::BTreeMap;
    use std::mem::{align_of, offset_of, size_of};

    /// Rows of the `//!` tables of this file whose first cell is `` `Name` ``.
    fn doc_rows() -> Vec<Vec<String>> {
        include_str!("lib.rs")
            .lines()
            .filter_map(|l| l.strip_prefix("//! |"))
            .map(|l| {
                l.split('|')
                    .map(|c| c.trim().trim_matches('`').to_string())
                    .filter(|c| !c.is_empty())
                    .collect::<Vec<_>>()
            })
            .filter(|cells| cells.len() >= 4 && cells[0].ends_with("Msg"))
            .collect()
    }

    #[test]
    fn doc_tables_match_layout() {
        // (type, field) -> (offset, size)
        let mut actual: BTreeMap<(&str, &str), (usize, usize)> = BTreeMap::new();
        macro_rules! field {
            ($t:ident, $f:ident) => {{
                let v = $t::ZERO;
                actual.insert(
                    (stringify!($t), stringify!($f)),
                    (offset_of!($t, $f), size_of_val(&v.$f)),
                );
            }};
        }
        field!(AgentStateMsg, state);
        field!(AgentStateMsg, last_modes);
        field!(AgentStateMsg, status);
        field!(AgentStateMsg, flags);
        field!(AgentStateMsg, _pad);
        field!(AgentStateMsg, wake);
        field!(SwarmStateMsg, step);
        field!(SwarmStateMsg, n_agents);
        field!(SwarmStateMsg, horizon);
        field!(SwarmStateMsg, command);
        field!(SwarmStateMsg, n_obstacles);
        field!(SwarmStateMsg, cutoff_ns);
        field!(SwarmStateMsg, agents);
        field!(SwarmStateMsg, obstacles);
        field!(ObstacleMsg, centre);
        field!(ObstacleMsg, velocity);
        field!(ObstacleMsg, radius);
        field!(ObstacleMsg, _pad);
        field!(PlanMsg, step);
        field!(PlanMsg, agent);
        field!(PlanMsg, horizon);
        field!(PlanMsg, status);
        field!(PlanMsg, modes);
        field!(PlanMsg, unread);
        field!(PlanMsg, _pad);
        field!(PlanMsg, pid);
        field!(PlanMsg, solve_time_s);
        field!(PlanMsg, cost);
        field!(PlanMsg, state);
        field!(PlanMsg, predicted);
        field!(PlanMsg, published_ns);
        field!(PlanMsg, woken_ns);
        field!(PlanMsg, released_ns);

        let types: BTreeMap<&str, (&str, usize, usize)> = [
            (
                "AgentStateMsg",
                (
                    msg::type_name_of::<AgentStateMsg>(),
                    size_of::<AgentStateMsg>(),
                    align_of::<AgentStateMsg>(),
                ),
            ),
            (
                "ObstacleMsg",
                (
                    msg::type_name_of::<ObstacleMsg>(),
                    size_of::<ObstacleMsg>(),
                    align_of::<ObstacleMsg>(),
                ),
            ),
            (
                "SwarmStateMsg",
                (
                    msg::type_name_of::<SwarmStateMsg>(),
                    size_of::<SwarmStateMsg>(),
                    align_of::<SwarmStateMsg>(),
                ),
            ),
            (
                "PlanMsg",
                (
                    msg::type_name_of::<PlanMsg>(),
                    size_of::<PlanMsg>(),
                    align_of::<PlanMsg>(),
                ),
            ),
        ]
        .into_iter()
        .collect();

        let mut documented_fields = BTreeMap::new();
        let mut documented_types = BTreeMap::new();
        for row in doc_rows() {
            if row[1].starts_with("swarm::") {
                documented_types.insert(
                    row[0].clone(),
                    (
                        row[1].clone(),
                        row[2].parse::<usize>().unwrap(),
                        row[3].parse::<usize>().unwrap(),
                    ),
                );
            } else {
                let off: usize = row[3]
                    .parse()
                    .unwrap_or_else(|_| panic!("offset in {row:?}"));
                let size: usize = row[4].parse().unwrap_or_else(|_| panic!("size in {row:?}"));
                documented_fields.insert((row[0].clone(), row[1].clone()), (off, size));
            }
        }
        let actual_fields: BTreeMap<(String, String), (usize, usize)> = actual
            .into_iter()
            .map(|((t, f), v)| ((t.to_string(), f.to_string()), v))
            .collect();
        assert_eq!(
            documented_fields, actual_fields,
            "field table vs offset_of!"
        );
        let actual_types: BTreeMap<String, (String, usize, usize)> = types
            .into_iter()
            .map(|(t, (n, s, a))| (t.to_string(), (n.to_string(), s, a)))
            .collect();
        assert_eq!(
            documented_types, actual_types,
            "type table vs size/align/type_name"
        );

        // Fields tile each type exactly: no implicit padding anywhere.
        for (t, (_, size, _)) in &actual_types {
            let mut spans: Vec<(usize, usize)> = actual_fields
                .iter()
                .filter(|((ty, _), _)| ty == t)
                .map(|(_, v)| *v)
                .collect();
            spans.sort();
            let mut at = 0;
            for (off, len) in spans {
                assert_eq!(off, at, "{t}: gap before offset {off}");
                at = off + len;
            }
            assert_eq!(at, *size, "{t}: trailing padding");
        }
    }

    #[test]
    fn service_table_names_match() {
        let doc = include_str!("lib.rs");
        for name in [
            STATE_SERVICE.to_string(),
            plan_service(0).replace('0', "{i}"),
        ] {
            assert!(
                doc.contains(&format!("| `{name}` |")),
                "{name} not in the service table"
            );
        }
        assert_eq!(services::PLAN_SLOTS, 8);
        assert_eq!(Sizing::for_agents(10).max_nodes, 13);
        assert_eq!(Sizing::for_agents(10).plan_max_readers, 12);
    }
}
