//! Internals shared by the coordinator and agent ports.

use core::time::Duration;

use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::prelude::{NodeName, ServiceName};

use crate::error::WaitError;
use crate::signal;

/// The iceoryx2 service variant every port of the run uses: `ipc::Service`
/// with the futex wake-up ([`crate::futex_event`]).
pub(crate) type Svc = crate::futex_event::Service;
pub(crate) type IpcNode = iceoryx2::node::Node<Svc>;
pub(crate) type Pub<T> = iceoryx2::port::publisher::Publisher<Svc, T, ()>;
pub(crate) type Sub<T> = iceoryx2::port::subscriber::Subscriber<Svc, T, ()>;
pub(crate) type PubSubFactory<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, T, ()>;
pub(crate) type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Svc>;
pub(crate) type IpcListener = Listener<Svc>;
pub(crate) type IpcNotifier = iceoryx2::port::notifier::Notifier<Svc>;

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

/// One blocking slice on `listener`, calling `on_event(id)` for every event
/// id that fired. An EINTR returns `Ok(0)` (the caller's loop then checks
/// for a termination request).
pub(crate) fn wait_slice(
    listener: &IpcListener,
    service: &str,
    slice: Duration,
    mut on_event: impl FnMut(usize),
) -> Result<u64, WaitError> {
    match listener.timed_wait(|ev| on_event(ev.id.as_value()), slice) {
        Ok(n) => Ok(n),
        Err(ListenerWaitError::InterruptSignal) => Ok(0),
        Err(e) => Err(WaitError::Internal {
            service: service.to_string(),
            cause: cause(e),
        }),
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
