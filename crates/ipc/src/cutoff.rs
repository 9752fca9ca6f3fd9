//! The realtime plan cut-off (issue 17): a late plan must not make the
//! agents that wait for it miss their deadline too.
//!
//! **Protocol.** For step k the realtime coordinator puts an absolute
//! cut-off into the state broadcast ([`crate::SwarmStateMsg::cutoff_ns`]):
//!
//! `cutoff_k = due_k + CUTOFF_FRACTION * T`, `due_k = t0 + k T` (the step's
//! start), T the period (`dt`),
//!
//! in CLOCK_MONOTONIC nanoseconds ([`monotonic_ns`]). Every plan is stamped
//! right before it is published ([`crate::PlanMsg::published_ns`]). A plan
//! stamped at or after the cut-off of its step is a deadline miss for its
//! agent (the coordinator applies its previous plan shifted by one step,
//! as for a plan that never came); an agent still waiting for a member's
//! plan at `cutoff_k + GRACE_FRACTION * T` stops waiting and plans with
//! that member following its previous plan shifted by one step (the
//! broadcast's `last_modes`; hold without one) — the very trajectory the
//! coordinator applies for a miss. So only the late agent misses; the
//! members waiting for it still have `(1 - CUTOFF_FRACTION - GRACE_FRACTION) T`
//! to solve and publish before the deadline `due_k + T`.
//!
//! **Time base.** On one host (iceoryx2, or anything with
//! [`crate::AgentTransport::shares_clock`]) every process reads the same
//! CLOCK_MONOTONIC: stamps and cut-off compare directly. Across hosts
//! (Zenoh) the clocks are not shared, so an agent maps its own clock onto
//! the coordinator's by the broadcast's arrival: it takes its receipt time
//! of the broadcast as `due_k` ([`ClockMap::from_receipt`]); its cut-off is
//! then its receipt time plus `CUTOFF_FRACTION * T`, and the stamps it puts
//! into its plans are in the coordinator's time base (offset by its own
//! receipt delay), so the coordinator judges them against the same cut-off
//! the agent used. Where the receipt delays of two agents differ by more
//! than the grace, they can disagree about a plan that lands within that
//! difference of the cut-off (a clock synchronisation would close it).
//!
//! Lockstep broadcasts carry cut-off 0 (none): nothing changes there.

use core::time::Duration;
use std::time::Instant;

/// The cut-off's place in the period: `cutoff = due + CUTOFF_FRACTION * T`.
pub const CUTOFF_FRACTION: f64 = 0.6;
/// How long after the cut-off an agent still waits for a member's plan
/// (`GRACE_FRACTION * T`), so that a plan stamped just before the cut-off
/// is seen.
pub const GRACE_FRACTION: f64 = 0.1;

/// CLOCK_MONOTONIC now, in nanoseconds (the clock `std::time::Instant`
/// reads on Linux).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC exists on
    // every Linux kernel.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// `at` on the [`monotonic_ns`] clock (to within the microsecond between
/// the two clock reads).
pub fn instant_ns(at: Instant) -> u64 {
    let now = Instant::now();
    let ns = monotonic_ns();
    if at >= now {
        ns.saturating_add((at - now).as_nanos() as u64)
    } else {
        ns.saturating_sub((now - at).as_nanos() as u64)
    }
}

/// `fraction * period` in nanoseconds.
pub fn fraction_ns(period: Duration, fraction: f64) -> u64 {
    (period.as_secs_f64() * fraction * 1e9).round() as u64
}

/// The cut-off of a step due at `due` with period `period`, in
/// [`monotonic_ns`] nanoseconds.
pub fn cutoff_of(due: Instant, period: Duration) -> u64 {
    instant_ns(due).saturating_add(fraction_ns(period, CUTOFF_FRACTION))
}

/// How an agent's clock maps onto the coordinator's (see the module doc):
/// `coordinator = local - offset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClockMap {
    offset: i128,
}

impl ClockMap {
    /// The clocks are the same (one host).
    pub const SHARED: ClockMap = ClockMap { offset: 0 };

    /// Across hosts: the broadcast with cut-off `cutoff_ns` (coordinator's
    /// clock) arrived at `received_ns` (local clock), which is taken as the
    /// step's start `cutoff_ns - CUTOFF_FRACTION * period`.
    pub fn from_receipt(received_ns: u64, cutoff_ns: u64, period: Duration) -> ClockMap {
        let due = cutoff_ns as i128 - fraction_ns(period, CUTOFF_FRACTION) as i128;
        ClockMap {
            offset: received_ns as i128 - due,
        }
    }

    /// A local time in the coordinator's time base (saturating at 0).
    pub fn to_coordinator(&self, local_ns: u64) -> u64 {
        (local_ns as i128 - self.offset).clamp(0, u64::MAX as i128) as u64
    }

    /// A coordinator time in the local time base (saturating at 0).
    pub fn to_local(&self, coordinator_ns: u64) -> u64 {
        (coordinator_ns as i128 + self.offset).clamp(0, u64::MAX as i128) as u64
    }
}

/// Whether a plan stamped `published_ns` counts for a step with cut-off
/// `cutoff_ns` (0: no cut-off, every plan counts). The one rule of the
/// coordinator and the agents.
pub const fn on_time(published_ns: u64, cutoff_ns: u64) -> bool {
    cutoff_ns == 0 || published_ns < cutoff_ns
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instants_map_onto_the_monotonic_clock() {
        let a = monotonic_ns();
        let later = instant_ns(Instant::now() + Duration::from_millis(40));
        let b = monotonic_ns();
        assert!(later >= a + 40_000_000 && later <= b + 40_000_000 + 1_000_000);
        let earlier = instant_ns(Instant::now() - Duration::from_millis(40));
        assert!(earlier + 40_000_000 <= monotonic_ns() + 1_000_000);
    }

    #[test]
    fn the_cut_off_rule() {
        assert!(on_time(5, 0), "no cut-off: every plan counts");
        assert!(on_time(0, 10));
        assert!(on_time(9, 10));
        assert!(!on_time(10, 10), "at the cut-off is late");
        assert!(!on_time(11, 10));
    }

    #[test]
    fn a_receipt_clock_map_puts_the_receipt_at_the_steps_start() {
        let period = Duration::from_millis(10);
        let cutoff = 1_000_000_000 + fraction_ns(period, CUTOFF_FRACTION);
        // Received at local 5 s: local 5 s is the step's start (1 s) there.
        let m = ClockMap::from_receipt(5_000_000_000, cutoff, period);
        assert_eq!(m.to_coordinator(5_000_000_000), 1_000_000_000);
        assert_eq!(m.to_local(cutoff), 5_000_000_000 + 6_000_000);
        assert_eq!(ClockMap::SHARED.to_coordinator(7), 7);
        assert_eq!(fraction_ns(period, CUTOFF_FRACTION), 6_000_000);
    }
}
