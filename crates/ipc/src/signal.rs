//! SIGINT/SIGTERM as values.
//!
//! iceoryx2 0.10 installs a process-wide handler for SIGINT, SIGTERM (and
//! several other non-fatal signals: SIGCONT, SIGQUIT, SIGTSTP, SIGTTIN,
//! SIGTTOU, SIGUSR1, SIGPROF, SIGURG, SIGVTALRM) the first time anything asks
//! it for a signal (`Node::wait`, a `WaitSet` wait). After that those signals
//! no longer terminate the process; they are only recorded. The ports of this
//! crate install the handler eagerly when they are created (so behaviour does
//! not depend on whether a wait already happened), check it around every
//! blocking wait, and report SIGINT as [`crate::WaitError::Interrupt`] and
//! SIGTERM as [`crate::WaitError::TerminationRequest`]. The first such
//! signal is sticky for the whole process: every later wait of every port set
//! returns it again at once, so a loop cannot miss it.

use std::sync::atomic::{AtomicU8, Ordering};

use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};

const NONE: u8 = 0;
const SIGINT: u8 = 1;
const SIGTERM: u8 = 2;

static TERMINATION: AtomicU8 = AtomicU8::new(NONE);

/// A termination request recorded by iceoryx2's signal handler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TerminationSignal {
    /// SIGINT (Ctrl-C).
    Interrupt,
    /// SIGTERM.
    Terminate,
}

/// Installs iceoryx2's signal handler now (idempotent). After this call
/// SIGINT/SIGTERM no longer kill the process; poll
/// [`termination_requested`] or use the ports' waits.
pub fn install_handler() {
    let _ = termination_requested();
}

/// The first SIGINT/SIGTERM received since the handler was installed, if
/// any (sticky; see the module doc).
pub fn termination_requested() -> Option<TerminationSignal> {
    // `last_signal` swaps the recorded signal out; fold it into our sticky flag.
    match SignalHandler::last_signal() {
        Some(NonFatalFetchableSignal::Interrupt) => {
            let _ = TERMINATION.compare_exchange(NONE, SIGINT, Ordering::SeqCst, Ordering::SeqCst);
        }
        Some(NonFatalFetchableSignal::Terminate) => {
            let _ = TERMINATION.compare_exchange(NONE, SIGTERM, Ordering::SeqCst, Ordering::SeqCst);
        }
        _ => {}
    }
    match TERMINATION.load(Ordering::SeqCst) {
        SIGINT => Some(TerminationSignal::Interrupt),
        SIGTERM => Some(TerminationSignal::Terminate),
        _ => None,
    }
}

/// Forgets a recorded termination request (tests, or a supervisor that
/// handled it and wants to continue).
pub fn clear_termination_request() {
    let _ = SignalHandler::last_signal();
    TERMINATION.store(NONE, Ordering::SeqCst);
}
