//! Internals shared by the coordinator and agent ports.

use core::time::Duration;

use iceoryx2::prelude::{NodeName, ServiceName};

use crate::error::WaitError;
use crate::signal;

/// The iceoryx2 service variant every port of the run uses.
pub(crate) type Svc = crate::SwarmService;
pub(crate) type IpcNode = iceoryx2::node::Node<Svc>;
pub(crate) type Pub<T> = iceoryx2::port::publisher::Publisher<Svc, T, ()>;
pub(crate) type Sub<T> = iceoryx2::port::subscriber::Subscriber<Svc, T, ()>;
pub(crate) type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>;
/// A plan blackboard (`swarm/plan/{i}`, key type `u64`).
pub(crate) type BoardFactory = iceoryx2::service::port_factory::blackboard::PortFactory<Svc, u64>;
pub(crate) type BoardReader = iceoryx2::port::reader::Reader<Svc, u64>;
pub(crate) type BoardWriter = iceoryx2::port::writer::Writer<Svc, u64>;
type PlanEntry = iceoryx2::port::reader::EntryHandle<Svc, u64, crate::msg::PlanMsg>;
pub(crate) type PlanEntryMut =
    iceoryx2::port::writer::EntryHandleMut<Svc, u64, crate::msg::PlanMsg>;

/// Longest single blocking slice: a signal that lands between our check and
/// the blocking syscall (so it does not interrupt it) delays the exit by at
/// most this much. Idle processes wake this often; that costs nothing.
pub(crate) const WAIT_SLICE: Duration = Duration::from_millis(100);

/// Result of a blocking wait that did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// At least one wake-up arrived (spurious ones possible: re-check data).
    Notified,
    /// The timeout passed without a wake-up.
    TimedOut,
}

pub(crate) fn service_name(name: &str) -> ServiceName {
    // Our names are short ASCII `swarm/...`; iceoryx2 accepts them.
    ServiceName::new(name).expect("swarm service names are valid iceoryx2 service names")
}

pub(crate) fn node_name(name: &str) -> NodeName {
    NodeName::new(name).expect("swarm node names are valid iceoryx2 node names")
}

pub(crate) fn cause<E: core::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

pub(crate) fn check_signal() -> Result<(), WaitError> {
    match signal::termination_requested() {
        Some(s) => Err(WaitError::from_signal(s)),
        None => Ok(()),
    }
}

fn errno_text(errno: i32) -> String {
    std::io::Error::from_raw_os_error(errno).to_string()
}

/// A failed wake-up on the [`crate::WakeBoard`] (a futex error: should not happen).
pub(crate) fn board_notify_error(errno: i32) -> crate::NotifyError {
    crate::NotifyError::Notify {
        service: crate::services::WAKE_BOARD.into(),
        cause: errno_text(errno),
    }
}

/// A failed wait on the [`crate::WakeBoard`] (a futex error: should not happen).
pub(crate) fn board_wait_error(errno: i32) -> WaitError {
    WaitError::Internal {
        service: crate::services::WAKE_BOARD.into(),
        cause: errno_text(errno),
    }
}

/// Classifies an iceoryx2 open error by its variant name.
pub(crate) fn open_error(service: &str, e: impl core::fmt::Debug) -> crate::OpenError {
    let c = cause(e);
    if c == "DoesNotExist" {
        crate::OpenError::ServiceMissing {
            service: service.to_string(),
        }
    } else if c.starts_with("Incompatible")
        || c.starts_with("DoesNotSupport")
        || c == "VersionMismatch"
    {
        crate::OpenError::Incompatible {
            service: service.to_string(),
            cause: c,
        }
    } else {
        crate::OpenError::Service {
            service: service.to_string(),
            cause: c,
        }
    }
}

/// A reader's view of one agent's plan blackboard: an entry handle per
/// slot, the slot followed, and the generation of every slot when last
/// looked at (see [`crate::PLAN_SLOTS`]).
///
/// The reader follows the live writer: the slot it reads stays the same
/// while that slot changes (or nothing does), and moves to another slot
/// only when that one was written and the followed one was not since the
/// last look — a restarted writer in the next slot, or, after a process of
/// the user scribbled over the board's shared memory, the real writer's
/// slot again once the scribbling stops. (It once moved up for good on any
/// change of the slot above: one scribble there and the reader followed a
/// slot no writer writes, for the rest of the run.)
pub(crate) struct PlanSlots {
    // Declared before the reader they read through (fields drop in order).
    entries: Vec<PlanEntry>,
    seen: Vec<iceoryx2::port::reader::BlackboardValue<crate::msg::PlanMsg>>,
    slot: usize,
    _reader: BoardReader,
}

impl PlanSlots {
    /// A new reader of `board`, at the highest slot ever written (the
    /// current writer's). Fails with iceoryx2's reason.
    pub(crate) fn open(board: &BoardFactory) -> Result<Self, String> {
        let reader = board.reader_builder().create().map_err(cause)?;
        let entries = (0..crate::PLAN_SLOTS)
            .map(|k| reader.entry::<crate::msg::PlanMsg>(&k))
            .collect::<Result<Vec<_>, _>>()
            .map_err(cause)?;
        let seen: Vec<_> = entries.iter().map(|e| e.get()).collect();
        let slot = (0..entries.len())
            .rev()
            .find(|&k| seen[k].pid != 0)
            .unwrap_or(0);
        Ok(PlanSlots {
            entries,
            seen,
            slot,
            _reader: reader,
        })
    }

    /// The followed writer's current plan (a copy; `pid` 0: nothing
    /// written yet). One generation check per slot (the other slots'
    /// cache lines are not written, so those are cache hits).
    pub(crate) fn current(&mut self) -> crate::msg::PlanMsg {
        let followed_changed = !self.entries[self.slot].is_up_to_date(&self.seen[self.slot]);
        let mut moved_to = None;
        for k in 0..self.entries.len() {
            if k != self.slot && !self.entries[k].is_up_to_date(&self.seen[k]) {
                self.seen[k] = self.entries[k].get();
                moved_to = Some(k);
            }
        }
        if let (false, Some(k)) = (followed_changed, moved_to) {
            self.slot = k;
        }
        let value = self.entries[self.slot].get();
        let plan = *value;
        self.seen[self.slot] = value;
        plan
    }
}
