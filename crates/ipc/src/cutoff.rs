//! The realtime plan cut-off (issue 17): a late plan must not make the
//! agents that wait for it miss their deadline too.
//!
//! **Protocol.** For step k the realtime coordinator puts an absolute
//! cut-off into the state broadcast ([`crate::SwarmStateMsg::cutoff_ns`]):
//!
//! `C = due_k + CUTOFF_FRACTION * T`, `due_k = t0 + k T` (the step's start),
//! T the period (`dt`), in CLOCK_MONOTONIC nanoseconds ([`monotonic_ns`]);
//! `g = GRACE_FRACTION * T`. Every plan is stamped right before it is
//! published ([`crate::PlanMsg::published_ns`]).
//!
//! **On one host the verdict words decide** ([`crate::verdict`]: a word per
//! agent on the wake board; an agent marks itself waiting when it starts to
//! wait, and whoever passes C first seals it). The stamped waiting markers
//! below are the rule of transports without shared memory (Zenoh, across
//! hosts): with them an agent woken at C must publish its marker by
//! `C + 2g`, which a busy machine does not grant every waiting agent.
//!
//! * At C the coordinator wakes every agent without a plan yet (an agent
//!   waiting for a member sleeps until that member wakes it, by the wake
//!   schedule, so it would not even take the broadcast).
//! * At `C + g` an agent still waiting for members' plans publishes a
//!   **waiting marker** ([`crate::PLAN_WAITING`], stamped `released_ns`):
//!   "alive, waiting, my plan follows".
//! * At `C + 2g` ([`release_deadline`]) it stops waiting for every missing
//!   member without a marker stamped before `C + 2g`: those are planned
//!   with on their previous plan shifted by one step (the broadcast's
//!   `last_modes`; hold without one), the trajectory the coordinator
//!   applies for a miss. Members with a marker are still waited for: they
//!   are blocked behind a late one themselves, and plan as soon as it is
//!   cut (a chain behind the late agent resolves level by level).
//! * A plan **counts** ([`plan_counts`], the one rule of the coordinator
//!   and of the agents) if it is stamped before C, or if its agent's marker
//!   was stamped before `C + 2g` (and it reaches the coordinator by the
//!   deadline `due_k + T`, as any plan). Any other plan is a deadline miss
//!   of its agent, exactly as if it never came.
//!
//! So only the late agent misses; the members waiting for it have
//! `(1 - CUTOFF_FRACTION - 2 GRACE_FRACTION) T` to solve and publish before
//! the deadline. An agent that is itself past the cut-off still publishes
//! (stamped: the coordinator decides).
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
/// Late in the period: a plan after C is a miss even if it would have come
/// by the deadline, so C must not cut a long step short (at n = 150 under
/// fifo the p99 of the step's critical path is ~9 ms of T = 10 ms, and a
/// cut-off at 0.6 T turned ~5% of all plans into misses:
/// `docs/speed.md`).
pub const CUTOFF_FRACTION: f64 = 0.9;
/// The grace g = `GRACE_FRACTION * T`: at `C + g` the agents still waiting
/// publish their waiting markers, at `C + 2g` they stop waiting for the
/// members without one (time for a plan or marker stamped just before
/// its limit to be seen).
pub const GRACE_FRACTION: f64 = 0.02;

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

/// `C + g`: when an agent still waiting publishes its waiting marker.
pub fn marker_time(cutoff_ns: u64, period: Duration) -> u64 {
    cutoff_ns.saturating_add(fraction_ns(period, GRACE_FRACTION))
}

/// `C + 2g`: a waiting marker stamped before it keeps its agent's plan
/// counting; at it the agents stop waiting for members without one.
pub fn release_deadline(cutoff_ns: u64, period: Duration) -> u64 {
    cutoff_ns.saturating_add(2 * fraction_ns(period, GRACE_FRACTION))
}

/// Whether a waiting marker stamped `released_ns` counts (see the module doc).
pub fn marker_counts(released_ns: u64, cutoff_ns: u64, period: Duration) -> bool {
    released_ns != 0 && released_ns < release_deadline(cutoff_ns, period)
}

/// Whether a plan counts for a step with cut-off `cutoff_ns` (0: no
/// cut-off, every plan counts): stamped before the cut-off, or its agent's
/// waiting marker stamped before [`release_deadline`]. The one rule of the
/// coordinator and the agents.
pub fn plan_counts(plan: &crate::PlanMsg, cutoff_ns: u64, period: Duration) -> bool {
    cutoff_ns == 0
        || plan.published_ns < cutoff_ns
        || marker_counts(plan.released_ns, cutoff_ns, period)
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
        let t = Duration::from_millis(100);
        let c = 1_000_000_000;
        let g = fraction_ns(t, GRACE_FRACTION);
        assert_eq!(g, 2_000_000, "GRACE_FRACTION 0.02 of 100 ms");
        let plan = |published_ns, released_ns| crate::PlanMsg {
            published_ns,
            released_ns,
            ..crate::PlanMsg::ZERO
        };
        assert!(
            plan_counts(&plan(5, 0), 0, t),
            "no cut-off: every plan counts"
        );
        assert!(plan_counts(&plan(0, 0), c, t));
        assert!(plan_counts(&plan(c - 1, 0), c, t));
        assert!(!plan_counts(&plan(c, 0), c, t), "at the cut-off is late");
        assert!(!plan_counts(&plan(c + 1, 0), c, t));
        // Released by a marker before C + 2g: counts however late.
        assert!(plan_counts(&plan(c + 40 * g, c + g), c, t));
        assert!(plan_counts(&plan(c + 40 * g, c + 2 * g - 1), c, t));
        assert!(!plan_counts(&plan(c + 40 * g, c + 2 * g), c, t));
        assert_eq!(marker_time(c, t), c + g);
        assert_eq!(release_deadline(c, t), c + 2 * g);
    }

    #[test]
    fn a_receipt_clock_map_puts_the_receipt_at_the_steps_start() {
        let period = Duration::from_millis(10);
        let cutoff = 1_000_000_000 + fraction_ns(period, CUTOFF_FRACTION);
        // Received at local 5 s: local 5 s is the step's start (1 s) there.
        let m = ClockMap::from_receipt(5_000_000_000, cutoff, period);
        assert_eq!(m.to_coordinator(5_000_000_000), 1_000_000_000);
        assert_eq!(m.to_local(cutoff), 5_000_000_000 + 9_000_000);
        assert_eq!(ClockMap::SHARED.to_coordinator(7), 7);
        assert_eq!(
            fraction_ns(period, CUTOFF_FRACTION),
            9_000_000,
            "CUTOFF_FRACTION 0.9 of 10 ms"
        );
    }
}
