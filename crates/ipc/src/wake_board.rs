//! The run's wake board: how the processes of a run wake each other.
//!
//! One small shared-memory segment per run, `/dev/shm/<prefix>wake_board`
//! (the namespace's prefix, so [`crate::RunNamespace::remove_files`]
//! removes it with the rest), created by the coordinator before any agent
//! starts and mapped by every agent. It replaces one iceoryx2 event service
//! per agent plus the coordinator's (n + 1 services, a notifier per
//! neighbour) because of what a wake-up costs on the step's critical path:
//!
//! * The coordinator wakes every agent that waits for no one (level 0 of the
//!   dependency graph, SPEC §3) at the start of each step: 14 of 20 agents
//!   in a spread n = 20 swarm, 55 of 150 at n = 150. One event notify per
//!   agent was ~5.8 us of the coordinator's time each (83 us per step at
//!   n = 20, in which only the other core works). Here the agents are in
//!   groups of 32 sharing one futex word, and one `FUTEX_WAKE_BITSET` wakes
//!   every sleeping agent of a group named in the call: at most
//!   `ceil(n / 32)` system calls however many agents are woken.
//! * An agent woke its members through a notifier per member, which it had
//!   to create first (~0.2 ms, half of what subscribing to a new neighbour
//!   cost). Here every agent is reachable through the one mapping.
//!
//! ## Protocol
//!
//! Group `g` holds agents `32 g .. 32 g + 31` (bit `b` = agent `32 g + b`);
//! the coordinator has a group of its own (bit 0). A group is three words:
//! `seq` (the futex word), `sleeping` (bit b: its owner is in, or about to
//! enter, `FUTEX_WAIT_BITSET` on `seq` with bitset `1 << b`) and `pending`
//! (bit b: a wake-up its owner has not consumed). The coordinator's pending
//! set is the 256-bit mask `woke_coordinator` instead: bit j = "agent j woke
//! you", so it drains the plans of exactly those agents (and of whoever they
//! waited for). Its `gate` word, `(k as u32) << 32 | c`, counts the sinks of
//! step k (agents no one waits for) that have not finished yet: a sink's
//! wake-up after its plan of step k sets its bit and counts the gate down,
//! and only the one that reaches 0 (or any, once the gate is open, or for
//! another step) wakes the coordinator — one wake-up per step instead of
//! one per sink that finds it asleep.
//!
//! * **wake(mask)**: `pending |= mask`; `seq += 1`; if `sleeping & mask != 0`,
//!   `FUTEX_WAKE_BITSET(seq, sleeping & mask)`. No system call when no one
//!   named sleeps.
//! * **wait(bit)**: if the pending bit is set, clear it and return. Else
//!   `s = seq`; `sleeping |= bit`; if now pending, undo and return; else
//!   `FUTEX_WAIT_BITSET(seq, s, bit, timeout)`; `sleeping &= !bit`; loop.
//!
//! All of these are `SeqCst` read-modify-writes or loads, so either the
//! waker sees the sleeping bit (and wakes it) or the waiter sees the pending
//! bit; and a wake-up between the waiter's read of `seq` and its system call
//! changes `seq`, so the kernel refuses to sleep (`EAGAIN`). No wake-up is
//! lost. A wake-up persists until consumed: "check the data, then wait"
//! loses none; wake-ups are not counted (two before a wait end one wait).
//! The futex is shared (not process-private): the word lives in a mapping
//! every process of the run shares. Under `SCHED_FIFO` the kernel wakes the
//! sleepers of one call highest priority first.
//!
//! A process that can open the segment (the run's user) can forge wake-ups
//! or clear bits: that changes timing only (every wait is bounded and every
//! caller re-checks its data after a wait), never a result — the `rogue`
//! fault test does it during a live run.
//!
//! Linux only (the futex system call).

use core::ptr::NonNull;
use core::sync::atomic::{AtomicU32, AtomicU64, Ordering::SeqCst};
use core::time::Duration;
use std::ffi::CString;

use crate::msg::MAX_AGENTS;
use crate::namespace::RunNamespace;

/// Agents per futex word (the bits of a futex bitset).
pub const GROUP_SIZE: usize = 32;
/// Agent groups of the board (`MAX_AGENTS / GROUP_SIZE`).
pub const GROUPS: usize = MAX_AGENTS / GROUP_SIZE;
/// File name of the board under `/dev/shm`, after the namespace prefix.
pub const BOARD_NAME: &str = "wake_board";
/// Written last by the creator: the board is initialised.
const MAGIC: u32 = 0x5357_4b42; // "SWKB"
/// Layout version (bumped when [`Layout`] changes).
const VERSION: u32 = 3;

/// One futex word and the bit sets that go with it (a cache line).
#[repr(C, align(64))]
struct Group {
    seq: AtomicU32,
    sleeping: AtomicU32,
    pending: AtomicU32,
    /// Bit b: agent `32 g + b` has the board open (set on open, cleared on
    /// drop; a SIGKILLed agent's bit stays until it is restarted).
    present: AtomicU32,
}

/// The segment's layout (`#[repr(C)]`, 2752 bytes).
#[repr(C)]
struct Layout {
    magic: AtomicU32,
    version: AtomicU32,
    n: AtomicU32,
    _pad: [u32; 13],
    groups: [Group; GROUPS],
    /// The coordinator's futex word (bit 0); its `pending` is unused.
    coordinator: Group,
    /// Bit j: agent j woke the coordinator and it has not looked yet.
    woke_coordinator: [AtomicU64; MAX_AGENTS / 64],
    /// The coordinator's gate: `(step as u32) << 32 | sinks still to
    /// finish that step`; see [`WakeBoard::expect_sinks`].
    gate: AtomicU64,
    _pad_gate: [u64; 3],
    /// Per agent: its realtime cut-off verdict word ([`crate::verdict`]).
    verdicts: [AtomicU64; MAX_AGENTS],
}

const _: () =
    assert!(core::mem::size_of::<Layout>() == 64 + 64 * GROUPS + 64 + 64 + 8 * MAX_AGENTS);
const _: () = assert!(core::mem::size_of::<Layout>() == 2752);

/// Opening or creating the board failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BoardError {
    /// No board exists for the run (yet): the coordinator has not created it.
    Missing,
    /// The board exists but was made for another swarm size or layout.
    Incompatible {
        /// What does not match.
        why: String,
    },
    /// A system call failed.
    System {
        /// Which one.
        call: &'static str,
        /// `errno`.
        errno: i32,
    },
}

impl core::fmt::Display for BoardError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BoardError::Missing => write!(f, "the run's wake board does not exist (yet)"),
            BoardError::Incompatible { why } => write!(f, "incompatible wake board: {why}"),
            BoardError::System { call, errno } => write!(
                f,
                "{call} on the wake board failed: {}",
                std::io::Error::from_raw_os_error(*errno)
            ),
        }
    }
}

impl std::error::Error for BoardError {}

fn errno() -> i32 {
    std::io::Error::last_os_error()
        .raw_os_error()
        .unwrap_or(libc::EINVAL)
}

/// The wake board of one run, mapped into this process. `Send` and `Sync`:
/// every access is atomic.
pub struct WakeBoard {
    layout: NonNull<Layout>,
    n: usize,
    /// The creator unlinks the segment on drop.
    owned_name: Option<CString>,
    /// The agent whose `present` bit this handle set (cleared on drop).
    present: Option<usize>,
}

// SAFETY: the mapping is valid until `Drop` and only accessed through atomics.
unsafe impl Send for WakeBoard {}
// SAFETY: as above.
unsafe impl Sync for WakeBoard {}

impl core::fmt::Debug for WakeBoard {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("WakeBoard")
            .field("n", &self.n)
            .field("owner", &self.owned_name.is_some())
            .finish_non_exhaustive()
    }
}

fn shm_name(ns: &RunNamespace) -> CString {
    // The prefix is `sw<16 hex digits>.`: no NUL, no '/'.
    CString::new(format!("/{}{BOARD_NAME}", ns.prefix())).unwrap_or_default()
}

/// What a futex wait ended with.
enum Slept {
    /// Woken, or `seq` had moved on (`EAGAIN`), or a signal (`EINTR`).
    Woke,
    /// The slice's timeout passed.
    TimedOut,
}

fn monotonic_after(d: Duration) -> libc::timespec {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: valid out-pointer; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
    let nanos = now.tv_nsec as u64 + u64::from(d.subsec_nanos());
    libc::timespec {
        tv_sec: now
            .tv_sec
            .saturating_add(d.as_secs().min(i32::MAX as u64) as libc::time_t)
            .saturating_add((nanos / 1_000_000_000) as libc::time_t),
        tv_nsec: (nanos % 1_000_000_000) as libc::c_long,
    }
}

impl Group {
    fn word(&self) -> *mut u32 {
        self.seq.as_ptr()
    }

    /// Marks `mask` pending and wakes those of them that sleep. Returns
    /// whether a system call was made.
    fn wake(&self, mask: u32) -> Result<bool, i32> {
        if mask == 0 {
            return Ok(false);
        }
        self.pending.fetch_or(mask, SeqCst);
        self.wake_marked(mask)
    }

    /// The second half of [`Self::wake`], for a pending set kept elsewhere.
    fn wake_marked(&self, mask: u32) -> Result<bool, i32> {
        self.seq.fetch_add(1, SeqCst);
        let asleep = self.sleeping.load(SeqCst) & mask;
        if asleep == 0 {
            return Ok(false);
        }
        // SAFETY: the word is a valid, aligned u32 in a mapping that outlives
        // the call; FUTEX_WAKE_BITSET does not touch it.
        let r = unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word(),
                libc::FUTEX_WAKE_BITSET,
                i32::MAX,
                core::ptr::null::<libc::timespec>(),
                core::ptr::null::<u32>(),
                asleep,
            )
        };
        if r < 0 {
            Err(errno())
        } else {
            Ok(true)
        }
    }

    /// Sleeps as bit `bit` for at most `slice` unless `pending()` holds.
    fn sleep(&self, bit: u32, slice: Duration, pending: impl Fn() -> bool) -> Result<Slept, i32> {
        let seen = self.seq.load(SeqCst);
        self.sleeping.fetch_or(bit, SeqCst);
        if pending() {
            self.sleeping.fetch_and(!bit, SeqCst);
            return Ok(Slept::Woke);
        }
        let until = monotonic_after(slice);
        // SAFETY: as in `wake_marked`; FUTEX_WAIT_BITSET only reads the
        // word; the timespec is valid for the call.
        let r = unsafe {
            libc::syscall(
                libc::SYS_futex,
                self.word(),
                libc::FUTEX_WAIT_BITSET,
                seen,
                &until as *const libc::timespec,
                core::ptr::null::<u32>(),
                bit,
            )
        };
        let e = if r < 0 { errno() } else { 0 };
        self.sleeping.fetch_and(!bit, SeqCst);
        match e {
            0 | libc::EAGAIN | libc::EINTR => Ok(Slept::Woke),
            libc::ETIMEDOUT => Ok(Slept::TimedOut),
            e => Err(e),
        }
    }
}

/// The outcome of one [`WakeBoard`] wait slice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SliceEnd {
    /// A wake-up was consumed.
    Woken,
    /// A wake-up was consumed, but only after the slice had run out: it was
    /// marked pending while the agent slept and did not end the futex wait.
    /// Either it raced the timeout or the futex wake-up was lost (the pending
    /// bit recovered it). Callers treat it as [`SliceEnd::Woken`]; a test
    /// with a long slice and nothing else going on counts it as lost.
    WokenAtTimeout,
    /// Nothing yet (timeout, signal or a neighbour's wake-up): check and
    /// wait again if need be.
    Nothing,
}

impl WakeBoard {
    /// Creates the board of the run in `ns` for `n` agents (replacing a
    /// stale one a killed coordinator of the same run id left). The
    /// returned handle unlinks it on drop (mappings stay valid).
    pub fn create(ns: &RunNamespace, n: usize) -> Result<Self, BoardError> {
        if n == 0 || n > MAX_AGENTS {
            return Err(BoardError::Incompatible {
                why: format!("invalid agent count {n} (1..={MAX_AGENTS})"),
            });
        }
        let name = shm_name(ns);
        // SAFETY: a valid NUL-terminated name; a missing file is fine.
        unsafe { libc::shm_unlink(name.as_ptr()) };
        // SAFETY: as above.
        let fd = unsafe {
            libc::shm_open(
                name.as_ptr(),
                libc::O_RDWR | libc::O_CREAT | libc::O_EXCL | libc::O_CLOEXEC,
                0o600,
            )
        };
        if fd < 0 {
            return Err(BoardError::System {
                call: "shm_open",
                errno: errno(),
            });
        }
        let len = core::mem::size_of::<Layout>();
        // SAFETY: `fd` is ours; the new size is small.
        let r = unsafe { libc::ftruncate(fd, len as libc::off_t) };
        let map = if r == 0 {
            map_fd(fd, len)
        } else {
            Err(BoardError::System {
                call: "ftruncate",
                errno: errno(),
            })
        };
        // SAFETY: `fd` is ours; the mapping (if any) keeps the segment.
        unsafe { libc::close(fd) };
        let layout = match map {
            Ok(p) => p,
            Err(e) => {
                // SAFETY: as above.
                unsafe { libc::shm_unlink(name.as_ptr()) };
                return Err(e);
            }
        };
        let board = WakeBoard {
            layout,
            n,
            owned_name: Some(name),
            present: None,
        };
        // A new segment is all zero: every word starts at 0.
        let l = board.layout();
        l.version.store(VERSION, SeqCst);
        l.n.store(n as u32, SeqCst);
        l.magic.store(MAGIC, SeqCst);
        Ok(board)
    }

    /// Opens the board of the run in `ns` created for `n` agents.
    /// [`BoardError::Missing`] when it does not exist or is not initialised
    /// yet (retry), [`BoardError::Incompatible`] for another `n` or layout.
    pub fn open(ns: &RunNamespace, n: usize) -> Result<Self, BoardError> {
        let name = shm_name(ns);
        // SAFETY: a valid NUL-terminated name.
        let fd = unsafe { libc::shm_open(name.as_ptr(), libc::O_RDWR | libc::O_CLOEXEC, 0) };
        if fd < 0 {
            return match errno() {
                libc::ENOENT => Err(BoardError::Missing),
                e => Err(BoardError::System {
                    call: "shm_open",
                    errno: e,
                }),
            };
        }
        let len = core::mem::size_of::<Layout>();
        // SAFETY: `fd` is ours; `st` is a valid out-pointer.
        let size = unsafe {
            let mut st: libc::stat = core::mem::zeroed();
            if libc::fstat(fd, &mut st) == 0 {
                st.st_size as usize
            } else {
                0
            }
        };
        let map = if size < len {
            // Not sized yet (the creator is between open and ftruncate).
            Err(BoardError::Missing)
        } else {
            map_fd(fd, len)
        };
        // SAFETY: `fd` is ours.
        unsafe { libc::close(fd) };
        let board = WakeBoard {
            layout: map?,
            n,
            owned_name: None,
            present: None,
        };
        let l = board.layout();
        if l.magic.load(SeqCst) != MAGIC {
            return Err(BoardError::Missing);
        }
        let (version, made_for) = (l.version.load(SeqCst), l.n.load(SeqCst) as usize);
        if version != VERSION {
            return Err(BoardError::Incompatible {
                why: format!("layout version {version}, expected {VERSION}"),
            });
        }
        if made_for != n {
            return Err(BoardError::Incompatible {
                why: format!("made for {made_for} agents, opened for {n}"),
            });
        }
        Ok(board)
    }

    fn layout(&self) -> &Layout {
        // SAFETY: mapped, aligned (page) and sized for `Layout` until `Drop`.
        unsafe { self.layout.as_ref() }
    }

    /// Number of agents the board was made for.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Marks `agent` as having the board open (cleared when this handle is
    /// dropped) and clears the sleeping bit a killed predecessor may have
    /// left (which would cost every waker a needless system call). A
    /// wake-up it left pending only ends the new process's first wait
    /// early.
    pub fn attach_agent(&mut self, agent: usize) {
        if agent >= self.n {
            return;
        }
        let (g, bit) = (agent / GROUP_SIZE, 1u32 << (agent % GROUP_SIZE));
        let grp = &self.layout().groups[g];
        grp.sleeping.fetch_and(!bit, SeqCst);
        grp.present.fetch_or(bit, SeqCst);
        self.present = Some(agent);
    }

    /// Agents that have the board open (see [`Self::attach_agent`]).
    pub fn present_agents(&self) -> usize {
        self.layout()
            .groups
            .iter()
            .map(|g| g.present.load(SeqCst).count_ones() as usize)
            .sum()
    }

    /// Wakes the agents `agents` (indices `>= n` are skipped): one atomic
    /// `or` per group named, and a system call only for a group in which
    /// one of them sleeps. Returns the number of system calls made.
    pub fn wake_agents(&self, agents: impl IntoIterator<Item = usize>) -> Result<usize, i32> {
        let mut masks = [0u32; GROUPS];
        for a in agents {
            if a < self.n {
                masks[a / GROUP_SIZE] |= 1 << (a % GROUP_SIZE);
            }
        }
        self.wake_masks(&masks)
    }

    /// Wakes, per group `g`, the agents of bit set `masks[g]` (bits of
    /// agents `>= n` included: a forged wake-up reaches no one).
    pub fn wake_masks(&self, masks: &[u32; GROUPS]) -> Result<usize, i32> {
        let mut calls = 0;
        for (grp, &m) in self.layout().groups.iter().zip(masks) {
            calls += usize::from(grp.wake(m)?);
        }
        Ok(calls)
    }

    /// Wakes every agent `0..n`.
    pub fn wake_all_agents(&self) -> Result<usize, i32> {
        self.wake_agents(0..self.n)
    }

    /// Applies `op` to agent `agent`'s realtime cut-off verdict word for
    /// `step` ([`crate::verdict`]); `None` for an agent `>= n`.
    pub fn verdict(
        &self,
        agent: usize,
        step: u64,
        op: crate::verdict::VerdictOp,
    ) -> Option<crate::verdict::Verdict> {
        (agent < self.n).then(|| crate::verdict::apply(&self.layout().verdicts[agent], step, op))
    }

    /// Wakes the coordinator on behalf of `agent` (`< MAX_AGENTS`; the
    /// coordinator ignores ids `>= n`). Returns whether a system call was made.
    pub fn wake_coordinator(&self, agent: usize) -> Result<bool, i32> {
        self.mark_woke_coordinator(agent);
        self.layout().coordinator.wake_marked(1)
    }

    /// The coordinator, before broadcasting step `step`: `sinks` agents
    /// will call [`Self::wake_coordinator_after`] for it; the one that
    /// finishes last wakes it. (If one never does — dead, or slow in a
    /// realtime step — the coordinator's own timeout ends its wait.)
    pub fn expect_sinks(&self, step: u64, sinks: u32) {
        self.layout()
            .gate
            .store((u64::from(step as u32) << 32) | u64::from(sinks), SeqCst);
    }

    /// Agent `agent` has published its plan of `step`: tells the
    /// coordinator, and wakes it if this is the last sink of that step
    /// it expects, if it expects none (any more), or if it is in another
    /// step. Returns whether a system call was made.
    pub fn wake_coordinator_after(&self, agent: usize, step: u64) -> Result<bool, i32> {
        self.mark_woke_coordinator(agent);
        let l = self.layout();
        let tag = u64::from(step as u32);
        let mut v = l.gate.load(SeqCst);
        loop {
            let left = v & 0xffff_ffff;
            if v >> 32 != tag || left == 0 {
                break;
            }
            match l.gate.compare_exchange(v, v - 1, SeqCst, SeqCst) {
                Ok(_) if left > 1 => return Ok(false),
                Ok(_) => break,
                Err(now) => v = now,
            }
        }
        l.coordinator.wake_marked(1)
    }

    /// Sets `agent`'s bit of `woke_coordinator` (ids `>= MAX_AGENTS` have none).
    fn mark_woke_coordinator(&self, agent: usize) {
        if let Some(w) = self.layout().woke_coordinator.get(agent / 64) {
            w.fetch_or(1 << (agent % 64), SeqCst);
        }
    }

    fn coordinator_pending(&self) -> bool {
        self.layout()
            .woke_coordinator
            .iter()
            .any(|w| w.load(SeqCst) != 0)
    }

    /// The coordinator: takes the set of agents that woke it since the last
    /// call (`out[w]` bit b = agent `64 w + b`). Returns whether any did.
    pub fn take_coordinator_wakes(&self, out: &mut [u64; MAX_AGENTS / 64]) -> bool {
        let mut any = false;
        for (o, w) in out.iter_mut().zip(&self.layout().woke_coordinator) {
            *o = w.swap(0, SeqCst);
            any |= *o != 0;
        }
        any
    }

    /// The coordinator: sleeps for at most `slice` unless an agent woke it
    /// meanwhile ([`Self::take_coordinator_wakes`] tells who).
    pub fn coordinator_sleep(&self, slice: Duration) -> Result<SliceEnd, i32> {
        let l = self.layout();
        match l
            .coordinator
            .sleep(1, slice, || self.coordinator_pending())?
        {
            Slept::Woke | Slept::TimedOut if self.coordinator_pending() => Ok(SliceEnd::Woken),
            _ => Ok(SliceEnd::Nothing),
        }
    }

    /// Agent `agent`: consumes its pending wake-up, or sleeps for at most
    /// `slice` waiting for one.
    pub fn agent_wait(&self, agent: usize, slice: Duration) -> Result<SliceEnd, i32> {
        if agent >= self.n {
            return Err(libc::EINVAL);
        }
        let grp = &self.layout().groups[agent / GROUP_SIZE];
        let bit = 1u32 << (agent % GROUP_SIZE);
        let take = || grp.pending.fetch_and(!bit, SeqCst) & bit != 0;
        if take() {
            return Ok(SliceEnd::Woken);
        }
        let slept = grp.sleep(bit, slice, || grp.pending.load(SeqCst) & bit != 0)?;
        Ok(match (take(), slept) {
            (true, Slept::Woke) => SliceEnd::Woken,
            (true, Slept::TimedOut) => SliceEnd::WokenAtTimeout,
            (false, _) => SliceEnd::Nothing,
        })
    }
}

fn map_fd(fd: i32, len: usize) -> Result<NonNull<Layout>, BoardError> {
    // SAFETY: a shared read-write mapping of `len` bytes of our open `fd`.
    let p = unsafe {
        libc::mmap(
            core::ptr::null_mut(),
            len,
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED,
            fd,
            0,
        )
    };
    if p == libc::MAP_FAILED {
        return Err(BoardError::System {
            call: "mmap",
            errno: errno(),
        });
    }
    NonNull::new(p as *mut Layout).ok_or(BoardError::System {
        call: "mmap",
        errno: libc::EINVAL,
    })
}

impl Drop for WakeBoard {
    fn drop(&mut self) {
        if let Some(agent) = self.present.take() {
            let bit = 1u32 << (agent % GROUP_SIZE);
            self.layout().groups[agent / GROUP_SIZE]
                .present
                .fetch_and(!bit, SeqCst);
        }
        // SAFETY: the mapping was made by `map_fd` with this length and is
        // not used after this point.
        unsafe {
            libc::munmap(
                self.layout.as_ptr() as *mut libc::c_void,
                core::mem::size_of::<Layout>(),
            )
        };
        if let Some(name) = &self.owned_name {
            // SAFETY: a valid NUL-terminated name.
            unsafe { libc::shm_unlink(name.as_ptr()) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Instant;

    fn board(n: usize) -> (RunNamespace, WakeBoard) {
        let ns = RunNamespace::unique("wakeboard");
        let b = WakeBoard::create(&ns, n).expect("create");
        (ns, b)
    }

    #[test]
    fn a_wake_up_before_the_wait_is_kept_and_consumed_once() {
        let (ns, b) = board(40);
        let a = WakeBoard::open(&ns, 40).expect("open");
        b.wake_agents([3, 35]).expect("wake");
        let t = Duration::from_millis(1);
        assert_eq!(a.agent_wait(3, t), Ok(SliceEnd::Woken));
        assert_eq!(a.agent_wait(3, t), Ok(SliceEnd::Nothing));
        assert_eq!(a.agent_wait(35, t), Ok(SliceEnd::Woken));
        // A neighbour of the same group was not woken.
        assert_eq!(a.agent_wait(4, t), Ok(SliceEnd::Nothing));
    }

    #[test]
    fn the_coordinator_learns_who_woke_it() {
        let (_ns, b) = board(100);
        b.wake_coordinator(7).expect("wake");
        b.wake_coordinator(70).expect("wake");
        assert_eq!(
            b.coordinator_sleep(Duration::from_millis(1)),
            Ok(SliceEnd::Woken)
        );
        let mut who = [0u64; MAX_AGENTS / 64];
        assert!(b.take_coordinator_wakes(&mut who));
        assert_eq!(who[0], 1 << 7);
        assert_eq!(who[1], 1 << 6);
        assert!(!b.take_coordinator_wakes(&mut who));
        assert_eq!(
            b.coordinator_sleep(Duration::from_millis(1)),
            Ok(SliceEnd::Nothing)
        );
    }

    /// The real [`WakeBoard::agent_wait`] until woken, failing when a
    /// wake-up was found only at the slice's end. In the ping-pong below
    /// nothing else happens meanwhile and the slice is 5 s, so that is a lost
    /// futex wake-up (which `agent_wait` recovers from through the pending
    /// bit, a whole slice late).
    /// (Slices that end with nothing are a neighbour's wake-ups; after 20 s
    /// of them the partner is gone, e.g. failed its own check.)
    fn wait_or_lost(b: &WakeBoard, agent: usize) -> Result<(), &'static str> {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(20) {
            match b.agent_wait(agent, Duration::from_secs(5)) {
                Ok(SliceEnd::Woken) => return Ok(()),
                Ok(SliceEnd::WokenAtTimeout) => return Err("lost"),
                Ok(SliceEnd::Nothing) => continue,
                Err(_) => return Err("futex error"),
            }
        }
        Err("the partner stopped waking this agent")
    }

    #[test]
    fn a_sleeping_agent_is_woken_by_another_thread_and_no_wake_up_is_lost() {
        // Ping-pong between two threads through two agents' bits, once in
        // one group (each wake-up also bumps the other's futex word) and once
        // in two groups. (A wake-up that skips the futex call for a sleeper,
        // bit 2 masked out of `wake_marked`, fails it as "lost".)
        for (a, z) in [(0, 1), (0, GROUP_SIZE + 1)] {
            ping_pong(a, z);
        }
    }

    fn ping_pong(a: usize, z: usize) {
        let (_ns, b) = board(z + 1);
        let b = Arc::new(b);
        let rounds = 100_000;
        let other = {
            let b = Arc::clone(&b);
            std::thread::spawn(move || {
                for r in 0..rounds {
                    assert_eq!(wait_or_lost(&b, z), Ok(()), "{a}/{z} round {r}");
                    b.wake_agents([a]).expect("wake a");
                }
            })
        };
        let mut calls = 0;
        for r in 0..rounds {
            calls += b.wake_agents([z]).expect("wake z");
            assert_eq!(wait_or_lost(&b, a), Ok(()), "{a}/{z} round {r}");
        }
        other.join().expect("thread");
        // The other thread slept at least sometimes (else this tested nothing).
        assert!(calls > 0, "no wake-up needed a system call");
    }

    #[test]
    fn only_the_last_expected_sink_wakes_the_coordinator() {
        let (_ns, b) = board(10);
        let mut who = [0u64; MAX_AGENTS / 64];
        let asleep = || {
            b.layout().coordinator.sleeping.fetch_or(1, SeqCst);
        };
        // Pretend the coordinator sleeps, so every wake-up that is made is
        // a system call (seen in the return value).
        asleep();
        b.expect_sinks(7, 3);
        assert_eq!(b.wake_coordinator_after(1, 7), Ok(false));
        assert_eq!(b.wake_coordinator_after(2, 7), Ok(false));
        // Another step's (late) sink is not gated.
        assert_eq!(b.wake_coordinator_after(3, 6), Ok(true));
        assert_eq!(b.wake_coordinator_after(4, 7), Ok(true));
        // The gate is open now: every further one wakes.
        assert_eq!(b.wake_coordinator_after(5, 7), Ok(true));
        assert!(b.take_coordinator_wakes(&mut who));
        assert_eq!(who[0], 0b11_1110);
        // No sinks expected: open from the start.
        b.expect_sinks(8, 0);
        assert_eq!(b.wake_coordinator_after(1, 8), Ok(true));
    }

    #[test]
    fn a_wait_times_out_and_bad_agents_are_refused() {
        let (_ns, b) = board(3);
        let t0 = Instant::now();
        assert_eq!(
            b.agent_wait(2, Duration::from_millis(20)),
            Ok(SliceEnd::Nothing)
        );
        assert!(t0.elapsed() >= Duration::from_millis(19));
        assert_eq!(b.agent_wait(3, Duration::ZERO), Err(libc::EINVAL));
        // Out-of-range wake-ups are dropped (no agent 3 exists).
        assert_eq!(b.wake_agents([3, 200]), Ok(0));
    }

    #[test]
    fn open_checks_the_size_and_existence_and_the_creator_unlinks() {
        let ns = RunNamespace::unique("wakeboard-open");
        assert_eq!(WakeBoard::open(&ns, 5).err(), Some(BoardError::Missing));
        let b = WakeBoard::create(&ns, 5).expect("create");
        assert!(matches!(
            WakeBoard::open(&ns, 6),
            Err(BoardError::Incompatible { .. })
        ));
        let mut a = WakeBoard::open(&ns, 5).expect("open");
        a.attach_agent(4);
        assert_eq!(b.present_agents(), 1);
        drop(a);
        assert_eq!(b.present_agents(), 0);
        let path = format!("/dev/shm/{}{BOARD_NAME}", ns.prefix());
        assert!(std::path::Path::new(&path).exists());
        drop(b);
        assert!(!std::path::Path::new(&path).exists());
    }
}
