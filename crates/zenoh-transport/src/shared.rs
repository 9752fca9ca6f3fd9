//! What Zenoh's receiving thread and a transport's own thread share: a
//! board behind a mutex, a condition variable, and the board's wake-up
//! flag, which a callback sets ([`Shared::wake`]) and a wait consumes
//! ([`Shared::wait_woken`]). The agent and the coordinator each keep their
//! own board; the locking, waking and waiting are the same.

use core::time::Duration;
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::Instant;

use swarm_ipc::{WaitError, Wake};

use crate::WAIT_SLICE;

/// A board with a wake-up flag.
pub(crate) trait Pending {
    /// Set by a wake-up, cleared by the wait that takes it.
    fn pending(&mut self) -> &mut bool;
}

/// A board and the condition variable its waits block on.
#[derive(Debug)]
pub(crate) struct Shared<B> {
    board: Mutex<B>,
    cv: Condvar,
}

/// How long a wait until `deadline` (`None`: no deadline) may still block:
/// zero once it has passed, one [`WAIT_SLICE`] when there is no deadline.
pub(crate) fn time_left(deadline: Option<Instant>) -> Duration {
    match deadline {
        Some(d) => d.saturating_duration_since(Instant::now()),
        None => WAIT_SLICE,
    }
}

impl<B: Pending> Shared<B> {
    pub(crate) fn new(board: B) -> Self {
        Shared {
            board: Mutex::new(board),
            cv: Condvar::new(),
        }
    }

    /// The board (a thread that panicked holding it does not stop the
    /// others: poison is ignored).
    pub(crate) fn lock(&self) -> MutexGuard<'_, B> {
        self.board.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Sets the wake-up flag and wakes the waiting thread.
    pub(crate) fn wake(&self, mut b: MutexGuard<'_, B>) {
        *b.pending() = true;
        drop(b);
        self.cv.notify_all();
    }

    /// Blocks at most `slice` (or until woken) and gives the board back.
    pub(crate) fn wait_slice<'a>(
        &self,
        b: MutexGuard<'a, B>,
        slice: Duration,
    ) -> MutexGuard<'a, B> {
        self.cv
            .wait_timeout(b, slice)
            .map(|(g, _)| g)
            .unwrap_or_else(|e| e.into_inner().0)
    }

    /// Waits for a wake-up (taking it) at most `timeout`, in slices of at
    /// most [`WAIT_SLICE`] so that a termination signal ends the wait.
    pub(crate) fn wait_woken(&self, timeout: Duration) -> Result<Wake, WaitError> {
        let deadline = Instant::now().checked_add(timeout);
        let mut b = self.lock();
        loop {
            if let Some(e) = WaitError::termination() {
                return Err(e);
            }
            if *b.pending() {
                *b.pending() = false;
                return Ok(Wake::Notified);
            }
            let left = time_left(deadline);
            if left.is_zero() {
                return Ok(Wake::TimedOut);
            }
            b = self.wait_slice(b, left.min(WAIT_SLICE));
        }
    }
}
