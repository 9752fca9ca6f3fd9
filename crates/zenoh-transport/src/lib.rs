//! # swarm-zenoh — the swarm across hosts
//!
//! The second transport of the swarm (SPEC §5, "Across hosts"): the same
//! `swarm-coordinator` and `swarm-agent` state machines, the same
//! `#[repr(C)]` messages and the same validation as over iceoryx2, carried
//! by [Zenoh](https://zenoh.io) 1.10 over TCP so that the processes may run
//! on several hosts. [`ZenohCoordinator`] implements
//! [`swarm_ipc::CoordinatorTransport`], [`ZenohAgent`]
//! [`swarm_ipc::AgentTransport`].
//!
//! * **Key expressions** under the run id ([`keys`]): `swarm/<run>/state`,
//!   `swarm/<run>/plan/<i>`, and liveliness tokens
//!   `swarm/<run>/alive/coordinator`, `swarm/<run>/alive/agent/<i>`.
//! * **Payloads** are the messages' bytes ([`wire`]): a plan is its 504
//!   bytes, a broadcast its header and its n entries (`32 + 96 n` bytes).
//! * **Authentication** ([`key`]): every payload travels with a
//!   SipHash-2-4-128 tag under the run's key; a message without a valid
//!   tag is dropped (and counted under `rejected_messages`), so a process
//!   outside the run cannot inject a plan, however consistent.
//! * **Wake-ups**: a message's arrival is the wake-up (no wake board
//!   across hosts); the coordinator is woken once the step's plans are in.
//! * **Liveliness**: an agent whose token goes is dead (the coordinator
//!   fails it at once, `process died`); agents exit when the coordinator's
//!   token goes; a coordinator refuses to start while another of the same
//!   run id is alive or starting on the network (each declares a claim
//!   before it looks, so of two started together at most one runs).
//! * **Sessions** ([`settings`]): peer or client, explicit listen and
//!   connect endpoints, multicast scouting off: nothing leaves the
//!   configured endpoints.
//!
//! The clock across a network: in lockstep a step waits for every plan, so
//! latency only slows the run (each dependency level of a step costs one
//! network hop more); in realtime a plan that misses the period is a
//! deadline miss like any other.

#![warn(missing_docs)]

pub mod agent;
pub mod coordinator;
mod error;
pub mod key;
pub mod keys;
mod latest;
pub mod runtime;
pub mod settings;
mod shared;
pub mod wire;

pub use agent::ZenohAgent;
pub use coordinator::ZenohCoordinator;
pub use error::ZenohError;
pub use key::{RunKey, TAG_LEN};
pub use keys::Keys;
pub use settings::Settings;
/// The Zenoh crate this transport is built on (for tools and tests that
/// speak to a run directly, e.g. an observer or a forger).
pub use zenoh;

/// Longest single blocking slice of a wait (a signal is noticed this fast).
pub(crate) const WAIT_SLICE: core::time::Duration = core::time::Duration::from_millis(100);
