//! The realtime cut-off decided in shared memory (one host): one verdict
//! word per agent and step, so that "does agent j's plan of step k count?"
//! has one answer for every process, fixed by the order of atomic
//! operations, not by clock stamps read on a busy machine.
//!
//! **Why.** With only stamps ([`crate::cutoff`]'s waiting markers), an
//! agent blocked behind a late member at the cut-off C had to publish a
//! marker within `2 g` (0.4 ms at T = 10 ms) of C to keep its own plan
//! counting. Every such agent is woken at C at once; on two cores most of
//! them were not even running by `C + 2 g`, so one late agent made 30-50
//! of the agents behind it miss too (`docs/speed.md`). Here an agent says
//! "I am waiting" when it starts to wait, long before C, by one atomic
//! store; whoever passes C first fixes the verdict.
//!
//! **Protocol.** Agent j's word is `(k as u32) << 32 | phase` for the step
//! k it last touched:
//!
//! * j starts waiting for members: `Waiting` ([`VerdictOp::BeginWait`]);
//!   it has all of them (or stopped waiting): `Running`
//!   ([`VerdictOp::EndWait`]);
//! * right before j publishes its plan, and whoever sees that plan first
//!   (a member, the coordinator), **commits** it: `Done`
//!   ([`VerdictOp::Commit`]);
//! * at or after C, the coordinator (every agent without a plan) and each
//!   agent waiting for j **seals** j ([`VerdictOp::Seal`]): a `Waiting` j
//!   becomes `Held` (blocked behind a late member itself: its plan counts
//!   whenever it comes by the deadline, and the members waiting for it keep
//!   waiting), anything not yet decided becomes `Cut` (late: its plan does
//!   not count; it is planned with, and applied, on its previous plan
//!   shifted).
//!
//! `Done`, `Held` and `Cut` are final for the step: every operation is a
//! compare-and-swap that leaves a final word alone, so the first commit or
//! seal wins and every later reader sees the same verdict. A plan counts
//! if and only if its agent's word is `Done` or `Held` for its step
//! ([`Verdict::Counts`]); it must still reach the coordinator by the
//! deadline, as any plan. A word of a later step than the one asked about
//! is left alone and means `Cut` (the asker is behind).
//!
//! Only the realtime clock uses the words (a broadcast with a cut-off);
//! lockstep never reads them. Transports without shared memory (Zenoh,
//! across hosts) have none: there the waiting markers decide
//! ([`crate::cutoff`]). A process of the run's user can write the words
//! (as it can forge wake-ups): in a realtime run that can turn a plan into
//! a miss or keep a late one counting, which changes timing-dependent
//! results only; lockstep results cannot be touched this way.

use core::sync::atomic::{AtomicU64, Ordering::SeqCst};

/// What an agent or the coordinator does to a verdict word.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VerdictOp {
    /// Only look.
    Read,
    /// The agent starts waiting for members' plans.
    BeginWait,
    /// The agent stopped waiting (its members' plans are in, or cut).
    EndWait,
    /// The plan is (about to be) published, or was seen: it counts unless
    /// sealed already.
    Commit,
    /// The cut-off has passed: decide.
    Seal,
}

/// A word's verdict for one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Not decided yet (no plan committed, not sealed).
    Open,
    /// The plan counts: committed before the seal, or its agent was
    /// waiting when sealed (the plan follows).
    Counts,
    /// Sealed while neither committed nor waiting: the plan does not count.
    Cut,
}

const WAITING: u32 = 1;
const RUNNING: u32 = 2;
const DONE: u32 = 3;
const HELD: u32 = 4;
const CUT: u32 = 5;

fn verdict_of(phase: u32) -> Verdict {
    match phase {
        DONE | HELD => Verdict::Counts,
        CUT => Verdict::Cut,
        _ => Verdict::Open,
    }
}

/// Applies `op` to `word` for step `step` and returns the step's verdict
/// afterwards (see the module doc). Lock-free: one load and one
/// compare-and-swap, retried only when another process changed the word
/// in between.
pub fn apply(word: &AtomicU64, step: u64, op: VerdictOp) -> Verdict {
    let tag = step as u32;
    let mut cur = word.load(SeqCst);
    loop {
        let (at, phase) = ((cur >> 32) as u32, cur as u32);
        if at != tag {
            // Later step (wrapping): the asker is behind; never touched.
            if (at.wrapping_sub(tag) as i32) > 0 {
                return Verdict::Cut;
            }
        }
        let this = if at == tag { phase } else { 0 };
        let final_ = matches!(this, DONE | HELD | CUT);
        let next = match op {
            _ if final_ => return verdict_of(this),
            VerdictOp::Read => return verdict_of(this),
            VerdictOp::BeginWait => WAITING,
            VerdictOp::EndWait if this == WAITING => RUNNING,
            VerdictOp::EndWait => return verdict_of(this),
            VerdictOp::Commit => DONE,
            VerdictOp::Seal if this == WAITING => HELD,
            VerdictOp::Seal => CUT,
        };
        let new = (u64::from(tag) << 32) | u64::from(next);
        match word.compare_exchange(cur, new, SeqCst, SeqCst) {
            Ok(_) => return verdict_of(next),
            Err(now) => cur = now,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use VerdictOp::*;

    fn run(ops: &[(u64, VerdictOp)]) -> Vec<Verdict> {
        let w = AtomicU64::new(0);
        ops.iter().map(|&(k, op)| apply(&w, k, op)).collect()
    }

    #[test]
    fn a_plan_committed_before_the_seal_counts() {
        use Verdict::*;
        assert_eq!(
            run(&[(3, Read), (3, Commit), (3, Seal), (3, Read)]),
            [Open, Counts, Counts, Counts]
        );
        // Waited, had its members, then committed: counts.
        assert_eq!(
            run(&[(3, BeginWait), (3, EndWait), (3, Commit), (3, Seal)]),
            [Open, Open, Counts, Counts]
        );
    }

    #[test]
    fn an_agent_waiting_at_the_seal_is_held_and_its_plan_counts() {
        use Verdict::*;
        assert_eq!(
            run(&[
                (3, BeginWait),
                (3, Seal),
                (3, EndWait),
                (3, Commit),
                (3, Read)
            ]),
            [Open, Counts, Counts, Counts, Counts]
        );
    }

    #[test]
    fn an_agent_neither_waiting_nor_done_at_the_seal_is_cut_for_good() {
        use Verdict::*;
        // Never started the step (its word is the previous step's Done).
        assert_eq!(
            run(&[(2, Commit), (3, Seal), (3, BeginWait), (3, Commit)]),
            [Counts, Cut, Cut, Cut]
        );
        // Stopped waiting before the cut-off, then stalled.
        assert_eq!(
            run(&[(3, BeginWait), (3, EndWait), (3, Seal), (3, Commit)]),
            [Open, Open, Cut, Cut]
        );
    }

    #[test]
    fn each_step_starts_open_and_a_later_step_is_never_overwritten() {
        use Verdict::*;
        assert_eq!(
            run(&[(3, Seal), (4, Read), (4, Commit), (3, Seal), (3, Commit)]),
            [Cut, Open, Counts, Cut, Cut]
        );
        let w = AtomicU64::new(0);
        apply(&w, 4, Commit);
        let before = w.load(SeqCst);
        assert_eq!(apply(&w, 3, BeginWait), Cut);
        assert_eq!(w.load(SeqCst), before, "a step-3 op touched step 4's word");
        // Wrapping tags: step 2^32 is later than step 2^32 - 1.
        let w = AtomicU64::new(0);
        apply(&w, 1 << 32, Commit);
        assert_eq!(apply(&w, (1 << 32) - 1, Seal), Cut);
    }

    /// The first of a racing commit and seal wins, and every thread sees
    /// that one verdict.
    #[test]
    fn racing_commits_and_seals_agree() {
        for round in 0..200u64 {
            let w = std::sync::Arc::new(AtomicU64::new(0));
            let k = round + 1;
            apply(&w, k, BeginWait);
            apply(&w, k, EndWait);
            let threads: Vec<_> = (0..4)
                .map(|t| {
                    let w = w.clone();
                    std::thread::spawn(move || {
                        let op = if t % 2 == 0 { Commit } else { Seal };
                        apply(&w, k, op)
                    })
                })
                .collect();
            let seen: Vec<Verdict> = threads.into_iter().map(|t| t.join().unwrap()).collect();
            assert!(
                seen.iter().all(|v| *v == seen[0]),
                "round {round}: {seen:?}"
            );
            assert_eq!(apply(&w, k, Read), seen[0]);
            assert_ne!(seen[0], Verdict::Open);
        }
    }
}
