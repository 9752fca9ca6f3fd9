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
//! of the agents behind it miss too (`docs/speed.md`). Here nothing is
//! asked of a blocked agent at C: the coordinator decides from the step's
//! dependency graph, which it computed for the wake schedule anyway.
//!
//! **Protocol.** Agent j's word is `(k as u32) << 32 | phase` for the last
//! step k it was decided in:
//!
//! * right before j publishes its plan of step k, j **commits** it, and so
//!   does whoever sees that plan first (a member, the coordinator):
//!   `Done` ([`VerdictOp::Commit`]);
//! * at C the coordinator, before it wakes the agents without a plan,
//!   reads which agents have committed and seals each other agent i: if
//!   one of the members i waits for had not committed either, i is
//!   blocked behind a late agent and is **held** ([`VerdictOp::Hold`]: its
//!   plan counts whenever it comes by the deadline, and the members waiting
//!   for it keep waiting); otherwise i is late itself and is **cut**
//!   ([`VerdictOp::Cut`]: its plan does not count; the agents waiting for
//!   it plan with it, and the coordinator applies it, on its previous plan
//!   shifted by one step);
//! * an agent still waiting for a member after C reads the member's word
//!   ([`VerdictOp::Read`]): cut, it stops waiting for it; held or
//!   committed, it keeps waiting; undecided, the coordinator has not
//!   sealed yet and will wake it when it has.
//!
//! So a chain behind a late agent is held level by level, whatever its
//! agents were doing at C (asleep, not yet woken, not yet running), and
//! only the late agent misses. Every operation is a compare-and-swap that
//! leaves a decided word (`Done`, `Held`, `Cut` of that step) alone, so the
//! first commit or seal wins and every later reader sees the same verdict;
//! a commit that beats the seal counts, even after C. A plan counts if and
//! only if its agent's word is `Done` or `Held` for its step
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
    /// The plan is (about to be) published, or was seen: it counts unless
    /// sealed already.
    Commit,
    /// Seal: blocked behind a late member at the cut-off, the plan counts.
    Hold,
    /// Seal: late itself at the cut-off, the plan does not count.
    Cut,
}

/// A word's verdict for one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Not decided yet (no plan committed, not sealed).
    Open,
    /// The plan counts: committed before the seal, or held at it.
    Counts,
    /// Sealed as late: the plan does not count.
    Cut,
}

const DONE: u32 = 1;
const HELD: u32 = 2;
const CUT: u32 = 3;

fn verdict_of(phase: u32) -> Verdict {
    match phase {
        DONE | HELD => Verdict::Counts,
        CUT => Verdict::Cut,
        _ => Verdict::Open,
    }
}

/// Applies `op` to `word` for step `step` and returns the step's verdict
/// afterwards (see the module doc). Lock-free: one load and at most one
/// compare-and-swap, retried only when another process changed the word
/// in between.
pub fn apply(word: &AtomicU64, step: u64, op: VerdictOp) -> Verdict {
    let tag = step as u32;
    let mut cur = word.load(SeqCst);
    loop {
        let at = (cur >> 32) as u32;
        // A later step (wrapping): the asker is behind; never touched.
        if at != tag && (at.wrapping_sub(tag) as i32) > 0 {
            return Verdict::Cut;
        }
        let this = if at == tag { cur as u32 } else { 0 };
        let next = match op {
            _ if this != 0 => return verdict_of(this),
            VerdictOp::Read => return Verdict::Open,
            VerdictOp::Commit => DONE,
            VerdictOp::Hold => HELD,
            VerdictOp::Cut => CUT,
        };
        let new = (u64::from(tag) << 32) | u64::from(next);
        match word.compare_exchange(cur, new, SeqCst, SeqCst) {
            Ok(_) => return verdict_of(next),
            Err(now) => cur = now,
        }
    }
}

/// The coordinator's seal at the cut-off of step `step`: `committed[i]`
/// says whether agent i's word was committed when it looked (`deps[i]`: the
/// members i waits for). Each agent not committed is held if one of its
/// members was not committed either, else cut. Returns the verdict each
/// agent's word has after the seal (`op` applies it to agent i's word).
pub fn seal(
    committed: &[bool],
    deps: &[Vec<usize>],
    mut op: impl FnMut(usize, VerdictOp) -> Option<Verdict>,
    out: &mut Vec<Verdict>,
) {
    out.clear();
    for (i, &done) in committed.iter().enumerate() {
        let v = if done {
            Verdict::Counts
        } else {
            let blocked = deps.get(i).is_some_and(|d| {
                d.iter()
                    .any(|&j| !committed.get(j).copied().unwrap_or(true))
            });
            let how = if blocked {
                VerdictOp::Hold
            } else {
                VerdictOp::Cut
            };
            op(i, how).unwrap_or(Verdict::Open)
        };
        out.push(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Verdict as V;
    use VerdictOp::*;

    fn run(ops: &[(u64, VerdictOp)]) -> Vec<Verdict> {
        let w = AtomicU64::new(0);
        ops.iter().map(|&(k, op)| apply(&w, k, op)).collect()
    }

    #[test]
    fn a_plan_committed_before_the_seal_counts_and_the_first_decision_stays() {
        assert_eq!(
            run(&[(3, Read), (3, Commit), (3, Cut), (3, Read)]),
            [V::Open, V::Counts, V::Counts, V::Counts]
        );
        assert_eq!(
            run(&[(3, Hold), (3, Commit), (3, Cut), (3, Read)]),
            [V::Counts, V::Counts, V::Counts, V::Counts]
        );
        assert_eq!(
            run(&[(3, Cut), (3, Commit), (3, Hold), (3, Read)]),
            [V::Cut, V::Cut, V::Cut, V::Cut]
        );
    }

    #[test]
    fn each_step_starts_open_and_a_later_step_is_never_overwritten() {
        assert_eq!(
            run(&[(3, Cut), (4, Read), (4, Commit), (3, Cut), (3, Commit)]),
            [V::Cut, V::Open, V::Counts, V::Cut, V::Cut]
        );
        let w = AtomicU64::new(0);
        apply(&w, 4, Commit);
        let before = w.load(SeqCst);
        assert_eq!(apply(&w, 3, Hold), V::Cut);
        assert_eq!(w.load(SeqCst), before, "a step-3 op touched step 4's word");
        // Wrapping tags: step 2^32 is later than step 2^32 - 1.
        let w = AtomicU64::new(0);
        apply(&w, 1 << 32, Commit);
        assert_eq!(apply(&w, (1 << 32) - 1, Cut), V::Cut);
    }

    /// A chain 0 <- 1 <- 2 <- 3 (3 waits for 0, 1, 2), and 4 waiting for 0
    /// only: 1 is late while 0 has committed. Only 1 is cut; 2 and 3 are
    /// held behind it (whatever they were doing), 0 and 4 count.
    #[test]
    fn the_seal_cuts_the_late_agent_and_holds_the_chain_behind_it() {
        let deps = vec![vec![], vec![0], vec![0, 1], vec![0, 1, 2], vec![0]];
        let words: Vec<AtomicU64> = (0..5).map(|_| AtomicU64::new(0)).collect();
        let k = 7;
        apply(&words[0], k, Commit);
        apply(&words[4], k, Commit);
        let committed: Vec<bool> = words
            .iter()
            .map(|w| apply(w, k, Read) == V::Counts)
            .collect();
        let mut out = Vec::new();
        seal(
            &committed,
            &deps,
            |i, op| Some(apply(&words[i], k, op)),
            &mut out,
        );
        assert_eq!(out, [V::Counts, V::Cut, V::Counts, V::Counts, V::Counts]);
        // 2 and 3 are held, not committed: their plans, when they come, count.
        assert_eq!(apply(&words[2], k, Commit), V::Counts);
        assert_eq!(apply(&words[1], k, Commit), V::Cut);
        // The root itself late: it alone is cut.
        let words: Vec<AtomicU64> = (0..5).map(|_| AtomicU64::new(0)).collect();
        let committed = vec![false; 5];
        seal(
            &committed,
            &deps,
            |i, op| Some(apply(&words[i], k, op)),
            &mut out,
        );
        assert_eq!(out, [V::Cut, V::Counts, V::Counts, V::Counts, V::Counts]);
    }

    /// The first of a racing commit and seal wins, and every thread sees
    /// that one verdict.
    #[test]
    fn racing_commits_and_seals_agree() {
        for round in 0..200u64 {
            let w = std::sync::Arc::new(AtomicU64::new(0));
            let k = round + 1;
            let threads: Vec<_> = (0..4)
                .map(|t| {
                    let w = w.clone();
                    std::thread::spawn(move || {
                        let op = if t % 2 == 0 { Commit } else { Cut };
                        apply(&w, k, op)
                    })
                })
                .collect();
            let seen: Vec<V> = threads.into_iter().map(|t| t.join().unwrap()).collect();
            assert!(
                seen.iter().all(|v| *v == seen[0]),
                "round {round}: {seen:?}"
            );
            assert_eq!(apply(&w, k, Read), seen[0]);
            assert_ne!(seen[0], V::Open);
        }
    }
}
