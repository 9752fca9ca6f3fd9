//! Linux scheduling of a swarm's processes: the policy every agent runs
//! under and, with [`Scheduling::Fifo`], real-time priorities that follow
//! the step's dependency graph.
//!
//! **Why priorities.** A lockstep step is a graph of local solves (SPEC §3):
//! agent i solves (eq. 16) after every member j in `D_i` has published. On
//! `c` cores no schedule finishes a step in less than
//!
//! ```text
//! max( W / c , L ),     W = sum_i w_i,    L = max over chains of sum_{i in chain} w_i
//! ```
//!
//! with `w_i` agent i's time per step (solve plus messaging). The kernel's
//! fair scheduler runs the agents that are ready in an order of its own, so
//! an agent on the critical chain can wait behind agents that nothing waits
//! for (the coordinator's step report at `info` gives a run's bound in
//! solve times: `solve_per_core_us`, `solve_critical_path_us`).
//! Highest-level-first list scheduling closes most of the gap: among the
//! ready agents, run the one with the longest chain of dependents below it.
//! With `SCHED_FIFO` the kernel does exactly that if every agent's priority
//! grows with its **height**
//!
//! ```text
//! h(i) = 0                                  if no active agent waits for i
//!      = 1 + max_{d : i in D_d} h(d)         otherwise
//! prio(i) = AGENT_PRIORITY_MIN + min(h(i), AGENT_PRIORITY_MAX - AGENT_PRIORITY_MIN)
//! ```
//!
//! (`swarm_control::Schedule::height`). Since `j in D_i` implies
//! `h(j) >= h(i) + 1`, a member always outranks the agents waiting for it:
//! a woken agent never preempts the agent that woke it, and an agent that
//! busy-polls for a member's plan can never keep that member off a core.
//! Chains longer than the priority range share the top priority (no
//! preemption among equals; the poll is bounded). The coordinator runs at
//! [`COORDINATOR_PRIORITY`], above every agent, so its clock keeps time
//! (at [`AGENT_PRIORITY_MIN`] while it collects a lockstep step, so that a
//! sink waking it takes no core from an agent).
//!
//! `SCHED_FIFO` needs permission (root, `CAP_SYS_NICE`, or an
//! `RLIMIT_RTPRIO` of at least [`COORDINATOR_PRIORITY`], e.g. `ulimit -r
//! 49`); [`fifo_permitted`] asks the kernel without changing the caller.
//! Priorities stay below 50, the priority of the kernel's threaded
//! interrupt handlers on `PREEMPT_RT` kernels. The kernel's real-time
//! throttling (`/proc/sys/kernel/sched_rt_runtime_us`, 95% by default)
//! leaves the rest of the machine some time even under a runaway agent.
//!
//! **Short slices, without privileges.** Under the fair policies
//! (`SCHED_BATCH`, `SCHED_OTHER`) Linux 6.12 and later (EEVDF) let any
//! thread ask for its own time slice (`sched_setattr`'s `sched_runtime`,
//! clamped by the kernel to 0.1-100 ms; the default is about 0.75-3 ms).
//! A task's virtual deadline is its eligible time plus its slice, and the
//! scheduler runs the eligible task with the earliest deadline, so a task
//! with a short slice is picked sooner whenever it becomes runnable than a
//! task with the default one: an agent or the coordinator woken while a
//! compiler, a browser or another user's job holds the core gets it back
//! at the next scheduling point instead of a slice later. Every agent and
//! the coordinator ask for [`SHORT_SLICE`] ([`request_slice`]); their bursts
//! are tens of microseconds, so the short slice costs them nothing.
//! Earlier kernels accept the call and ignore the value.

use std::io;
use std::time::Duration;

/// The slice every swarm process asks for under the fair policies: the
/// kernel's minimum.
pub const SHORT_SLICE: Duration = Duration::from_micros(100);

/// `struct sched_attr` of `sched_setattr(2)` (its 56-byte version).
#[repr(C)]
#[derive(Debug, Default, Clone, Copy)]
struct SchedAttr {
    size: u32,
    policy: u32,
    flags: u64,
    nice: i32,
    priority: u32,
    runtime: u64,
    deadline: u64,
    period: u64,
    util_min: u32,
    util_max: u32,
}

const _: () = assert!(core::mem::size_of::<SchedAttr>() == 56);

fn get_attr(tid: i32) -> io::Result<SchedAttr> {
    let mut a = SchedAttr::default();
    // SAFETY: `a` is a writable `sched_attr` of the size passed.
    let r = unsafe {
        libc::syscall(
            libc::SYS_sched_getattr,
            tid,
            &mut a as *mut SchedAttr,
            core::mem::size_of::<SchedAttr>() as u32,
            0u32,
        )
    };
    if r == 0 {
        Ok(a)
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Asks the kernel for a time slice of `slice` for the calling thread
/// (threads it starts afterwards inherit it), keeping its policy, nice
/// value and flags; see the crate docs. Needs no permission. Does nothing
/// under a real-time policy, where slices do not apply.
pub fn request_slice(slice: Duration) -> io::Result<()> {
    let mut a = get_attr(0)?;
    let policy = a.policy as libc::c_int;
    if policy != libc::SCHED_OTHER && policy != libc::SCHED_BATCH {
        return Ok(());
    }
    a.size = core::mem::size_of::<SchedAttr>() as u32;
    a.runtime = u64::try_from(slice.as_nanos()).unwrap_or(u64::MAX);
    // SAFETY: `a` is a valid `sched_attr` for the duration of the call,
    // which only reads it.
    let r = unsafe { libc::syscall(libc::SYS_sched_setattr, 0, &a as *const SchedAttr, 0u32) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// [`request_slice`] of [`SHORT_SLICE`], as every swarm process does at
/// its start; a refusal is logged (the process runs on with the default
/// slice, slower under load but never wrong).
pub fn use_short_slice() {
    if let Err(e) = request_slice(SHORT_SLICE) {
        tracing::warn!("cannot ask for a short time slice: {e}; running with the default one");
    }
}

/// The time slice of thread `tid` (0: the calling one) as the kernel
/// reports it (the default one, or the one asked for; zero on kernels
/// before 6.12).
pub fn slice_of(tid: i32) -> io::Result<Duration> {
    Ok(Duration::from_nanos(get_attr(tid)?.runtime))
}

/// The priority of the coordinator under [`Scheduling::Fifo`].
pub const COORDINATOR_PRIORITY: i32 = 49;
/// The lowest agent priority (sinks of the dependency graph).
pub const AGENT_PRIORITY_MIN: i32 = 1;
/// The highest agent priority (heights of 47 and more).
pub const AGENT_PRIORITY_MAX: i32 = COORDINATOR_PRIORITY - 1;

// Below the kernel's threaded interrupt handlers (50 on PREEMPT_RT).
const _: () = assert!(COORDINATOR_PRIORITY < 50 && AGENT_PRIORITY_MIN < AGENT_PRIORITY_MAX);

/// The Linux scheduling policy the agents run under (`swarm run
/// --agent-scheduling`, `swarm-agent --scheduling`).
///
/// An agent's step ends with waking the members due next; under the default
/// policy (`SCHED_OTHER`) a woken agent usually preempts its waker on the
/// same core, which then needs a second context switch only to go to sleep
/// a few microseconds later. `SCHED_BATCH` tasks do not preempt on wake-up
/// (the kernel treats them as throughput work; their time slices are the
/// same): at n = 150 it removed ~90% of the run's involuntary context
/// switches, and most of the realtime clock's deadline misses
/// (`docs/speed-log.md`). Unprivileged: any process may move itself to
/// `SCHED_BATCH`. Under `SCHED_FIFO` the coordinator also sets every agent's priority each
/// step by its height in the dependency graph (see the crate docs); it
/// needs permission. Acts on the calling thread (an agent has one).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Scheduling {
    /// `SCHED_BATCH`: no preemption of a running agent by the agents it wakes.
    #[default]
    Batch,
    /// `SCHED_OTHER`, the Linux default (whatever the launcher ran under).
    Normal,
    /// `SCHED_FIFO`, priorities by height in the step's dependency graph
    /// (needs root, `CAP_SYS_NICE` or `ulimit -r 49`).
    Fifo,
}

impl Scheduling {
    /// The value of the command-line flag.
    pub fn as_str(self) -> &'static str {
        match self {
            Scheduling::Batch => "batch",
            Scheduling::Normal => "normal",
            Scheduling::Fifo => "fifo",
        }
    }

    /// Moves the calling thread to this policy as an agent: `Batch` to
    /// `SCHED_BATCH` (nice value unchanged), `Fifo` to `SCHED_FIFO` at
    /// [`AGENT_PRIORITY_MIN`] (the coordinator raises it by height);
    /// `Normal` leaves it as it is.
    pub fn apply(self) -> io::Result<()> {
        match self {
            Scheduling::Normal => Ok(()),
            Scheduling::Batch => set_policy(0, libc::SCHED_BATCH, 0),
            Scheduling::Fifo => set_policy(0, libc::SCHED_FIFO, AGENT_PRIORITY_MIN),
        }
    }
}

/// Moves the calling thread back to `SCHED_OTHER` if it runs under a
/// real-time policy (always permitted); leaves any other policy alone.
pub fn leave_realtime() -> io::Result<()> {
    let (policy, _) = policy_of(0)?;
    if policy == libc::SCHED_FIFO || policy == libc::SCHED_RR {
        set_policy(0, libc::SCHED_OTHER, 0)
    } else {
        Ok(())
    }
}

/// `sched_setscheduler(pid, policy, priority)`; pid 0 is the calling thread.
fn set_policy(pid: i32, policy: libc::c_int, priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid pointer for the duration of the call; the
    // call changes no memory of this process.
    let r = unsafe { libc::sched_setscheduler(pid, policy, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Moves the calling thread to `SCHED_FIFO` at `priority` (threads it
/// starts afterwards inherit it).
pub fn set_own_fifo_priority(priority: i32) -> io::Result<()> {
    set_policy(0, libc::SCHED_FIFO, priority)
}

/// Whether this process may use `SCHED_FIFO` up to [`COORDINATOR_PRIORITY`]:
/// asked on a short-lived thread, so the caller's own policy is untouched.
/// The error is the kernel's (`EPERM` without permission).
pub fn fifo_permitted() -> io::Result<()> {
    std::thread::spawn(|| set_policy(0, libc::SCHED_FIFO, COORDINATOR_PRIORITY))
        .join()
        .unwrap_or_else(|_| Err(io::Error::other("the probe thread panicked")))
}

/// The policy and (real-time) priority of process `pid` as the kernel
/// reports them, e.g. `(libc::SCHED_FIFO, 12)`.
pub fn policy_of(pid: i32) -> io::Result<(libc::c_int, i32)> {
    // SAFETY: querying another process's policy changes nothing.
    let policy = unsafe { libc::sched_getscheduler(pid) };
    if policy < 0 {
        return Err(io::Error::last_os_error());
    }
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid, writable pointer for the call.
    let r = unsafe { libc::sched_getparam(pid, &mut param) };
    if r != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok((policy, param.sched_priority))
}

/// An agent's `SCHED_FIFO` priority at height `h` (see the crate docs).
pub fn agent_priority(height: usize) -> i32 {
    let span = (AGENT_PRIORITY_MAX - AGENT_PRIORITY_MIN) as usize;
    AGENT_PRIORITY_MIN + height.min(span) as i32
}

/// Sets one process's `SCHED_FIFO` priority (a one-method seam, so the
/// bookkeeping of [`Priorities`] can be tested without permission).
pub trait PrioritySetter {
    /// Sets process `pid` to `SCHED_FIFO` at `priority`.
    fn set(&mut self, pid: u32, priority: i32) -> io::Result<()>;
}

/// The kernel: `sched_setscheduler(pid, SCHED_FIFO, priority)`.
#[derive(Debug, Default, Clone, Copy)]
pub struct Kernel;

impl PrioritySetter for Kernel {
    fn set(&mut self, pid: u32, priority: i32) -> io::Result<()> {
        let pid = i32::try_from(pid).map_err(|_| io::Error::from_raw_os_error(libc::ESRCH))?;
        set_policy(pid, libc::SCHED_FIFO, priority)
    }
}

/// What the coordinator knows of one agent's process.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum Agent {
    /// No process known yet.
    #[default]
    Unknown,
    /// Process `pid`, last set to `priority` (0: not yet).
    Known { pid: u32, priority: i32 },
    /// Process `pid` is not to be touched (not verifiably this run's agent,
    /// or the kernel refused); never retried for this pid.
    Skipped { pid: u32 },
}

/// Keeps every agent's `SCHED_FIFO` priority equal to [`agent_priority`]
/// of its height, with one system call per agent whose priority changed.
///
/// A pid comes from the agent's plans (`PlanMsg::pid`, stamped by the
/// ports), which any process of the run's user could forge: a new pid is
/// acted on only once `verify` accepts it (the coordinator checks that
/// `/proc/<pid>/cmdline` is an agent of this run with that index).
#[derive(Debug)]
pub struct Priorities {
    agents: Vec<Agent>,
}

/// What one [`Priorities::update`] did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Update {
    /// Priorities changed (system calls made that succeeded).
    pub changed: usize,
    /// Processes newly skipped (refused by `verify` or by the kernel).
    pub skipped: usize,
}

impl Priorities {
    /// For a swarm of `n` agents, none known yet.
    pub fn new(n: usize) -> Self {
        Self {
            agents: vec![Agent::Unknown; n],
        }
    }

    /// Brings agent `i`'s priority to `agent_priority(heights[i])` for every
    /// agent with a known pid (`pid_of(i)`, 0: unknown). A pid seen for the
    /// first time is checked with `verify`; a process the kernel refuses
    /// (`EPERM`) is skipped from then on, one that is gone (`ESRCH`) is
    /// forgotten until its agent shows a pid again.
    pub fn update(
        &mut self,
        heights: &[usize],
        pid_of: impl Fn(usize) -> u32,
        verify: impl Fn(usize, u32) -> bool,
        setter: &mut dyn PrioritySetter,
    ) -> Update {
        let mut done = Update::default();
        for (i, slot) in self.agents.iter_mut().enumerate() {
            let pid = pid_of(i);
            if pid == 0 {
                continue;
            }
            let current = match *slot {
                Agent::Skipped { pid: p } if p == pid => continue,
                Agent::Known { pid: p, priority } if p == pid => priority,
                _ => {
                    if !verify(i, pid) {
                        tracing::warn!(
                            agent = i,
                            pid,
                            "not this run's agent process: its priority is left alone"
                        );
                        *slot = Agent::Skipped { pid };
                        done.skipped += 1;
                        continue;
                    }
                    0
                }
            };
            let want = agent_priority(heights.get(i).copied().unwrap_or(0));
            if want == current {
                *slot = Agent::Known {
                    pid,
                    priority: current,
                };
                continue;
            }
            match setter.set(pid, want) {
                Ok(()) => {
                    *slot = Agent::Known {
                        pid,
                        priority: want,
                    };
                    done.changed += 1;
                }
                Err(e) if e.raw_os_error() == Some(libc::ESRCH) => *slot = Agent::Unknown,
                Err(e) => {
                    tracing::warn!(agent = i, pid, "cannot set SCHED_FIFO priority {want}: {e}");
                    *slot = Agent::Skipped { pid };
                    done.skipped += 1;
                }
            }
        }
        done
    }
}

/// Whether `/proc/<pid>/cmdline` is `swarm-agent` with `--run-id RUN_ID`
/// and `--agent I` (the launcher's and the printed manual command's form).
pub fn is_agent_process(pid: u32, run_id: &str, agent: usize) -> bool {
    let Ok(raw) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
        return false;
    };
    cmdline_is_agent(&raw, run_id, agent)
}

fn cmdline_is_agent(raw: &[u8], run_id: &str, agent: usize) -> bool {
    let args: Vec<&[u8]> = raw.split(|&b| b == 0).collect();
    let Some(exe) = args.first() else {
        return false;
    };
    let named = exe.ends_with(b"swarm-agent");
    let value = |flag: &[u8]| {
        args.windows(2)
            .find(|w| w[0] == flag)
            .map(|w| w[1])
            .or_else(|| {
                // `--flag=value`
                args.iter().find_map(|a| {
                    a.strip_prefix(flag)
                        .and_then(|rest| rest.strip_prefix(b"="))
                })
            })
    };
    let agent_s = agent.to_string();
    named
        && value(b"--run-id") == Some(run_id.as_bytes())
        && value(b"--agent") == Some(agent_s.as_bytes())
}

/// The PIDs of the live processes whose parent is `pid`, from `/proc`
/// (the supervisor's view of a run's processes; used by `swarm bench soak`
/// and the integration tests).
pub fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        if parent_in_stat(&stat) == Some(pid) {
            out.push(p);
        }
    }
    out
}

/// The parent PID of a `/proc/<pid>/stat` line: the field after the state,
/// after the command name (which may hold spaces and parentheses).
fn parent_in_stat(stat: &str) -> Option<u32> {
    let rest = stat.rsplit_once(')')?.1;
    rest.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a thread of its own, so the test runner's threads keep theirs.
    #[test]
    fn a_thread_gets_the_short_slice_it_asks_for_and_keeps_its_policy() {
        std::thread::spawn(|| {
            Scheduling::Batch
                .apply()
                .expect("SCHED_BATCH is unprivileged");
            // The kernel's default (1.4 ms on this project's machines).
            let before = slice_of(0).expect("getattr");
            assert!(before > SHORT_SLICE, "default slice {before:?}");
            request_slice(SHORT_SLICE).expect("setattr is unprivileged");
            // Linux 6.12 and later keep the value (this project's machines
            // run 6.18); the policy is unchanged.
            assert_eq!(slice_of(0).expect("getattr"), SHORT_SLICE);
            assert_eq!(policy_of(0).expect("policy").0, libc::SCHED_BATCH);
            // A thread started now inherits it.
            let child = std::thread::spawn(|| slice_of(0).expect("getattr"));
            assert_eq!(child.join().expect("child"), SHORT_SLICE);
        })
        .join()
        .expect("the probe thread");
    }

    #[derive(Default)]
    struct Recorder {
        calls: Vec<(u32, i32)>,
        refuse: Vec<(u32, i32)>,
    }

    impl PrioritySetter for Recorder {
        fn set(&mut self, pid: u32, priority: i32) -> io::Result<()> {
            self.calls.push((pid, priority));
            match self.refuse.iter().find(|r| r.0 == pid) {
                Some(&(_, errno)) => Err(io::Error::from_raw_os_error(errno)),
                None => Ok(()),
            }
        }
    }

    #[test]
    fn priorities_grow_with_height_below_the_coordinator_and_saturate() {
        assert_eq!(agent_priority(0), AGENT_PRIORITY_MIN);
        for h in 0..200 {
            assert!(agent_priority(h + 1) >= agent_priority(h));
            assert!(agent_priority(h) < COORDINATOR_PRIORITY);
            assert!(agent_priority(h) >= 1);
        }
        assert_eq!(agent_priority(46), 47);
        assert_eq!(agent_priority(47), AGENT_PRIORITY_MAX);
        assert_eq!(agent_priority(1000), AGENT_PRIORITY_MAX);
    }

    #[test]
    fn a_priority_is_set_once_and_again_only_when_it_changes() {
        let mut p = Priorities::new(3);
        let mut k = Recorder::default();
        let pids = [100u32, 0, 102];
        let pid_of = |i: usize| pids[i];
        let u = p.update(&[2, 5, 0], pid_of, |_, _| true, &mut k);
        assert_eq!(u.changed, 2);
        assert_eq!(k.calls, vec![(100, 3), (102, 1)]);
        // Same heights: no system call.
        let u = p.update(&[2, 5, 0], pid_of, |_, _| true, &mut k);
        assert_eq!(u, Update::default());
        assert_eq!(k.calls.len(), 2);
        // Agent 2 climbs; agent 0 stays.
        p.update(&[2, 5, 4], pid_of, |_, _| true, &mut k);
        assert_eq!(k.calls[2..], [(102, 5)]);
        // Agent 0 restarted as pid 200: set again even at the same height.
        let pids2 = [200u32, 0, 102];
        p.update(&[2, 5, 4], |i| pids2[i], |_, _| true, &mut k);
        assert_eq!(k.calls[3..], [(200, 3)]);
    }

    #[test]
    fn unverified_refused_and_vanished_processes_are_handled() {
        let mut p = Priorities::new(3);
        let mut k = Recorder {
            refuse: vec![(11, libc::EPERM), (12, libc::ESRCH)],
            ..Recorder::default()
        };
        let pids = [10u32, 11, 12];
        // Agent 0's pid is not verified: never touched.
        let verify = |i: usize, _pid: u32| i != 0;
        let u = p.update(&[1, 1, 1], |i| pids[i], verify, &mut k);
        assert_eq!(u.skipped, 2, "agent 0 unverified, agent 1 refused");
        assert_eq!(k.calls, vec![(11, 2), (12, 2)]);
        // Skipped pids are not retried; a vanished one is (it may be back).
        p.update(&[3, 3, 3], |i| pids[i], verify, &mut k);
        assert_eq!(k.calls[2..], [(12, 4)]);
    }

    #[test]
    fn only_this_runs_agent_with_that_index_is_recognised() {
        let line = |args: &[&str]| args.join("\0").into_bytes();
        let ok = line(&[
            "/x/swarm-agent",
            "--run-id",
            "r1",
            "--agent",
            "3",
            "--config",
            "c.toml",
        ]);
        assert!(cmdline_is_agent(&ok, "r1", 3));
        assert!(!cmdline_is_agent(&ok, "r1", 4));
        assert!(!cmdline_is_agent(&ok, "r2", 3));
        let eq = line(&["swarm-agent", "--agent=3", "--run-id=r1"]);
        assert!(cmdline_is_agent(&eq, "r1", 3));
        let other = line(&["/bin/sleep", "--run-id", "r1", "--agent", "3"]);
        assert!(!cmdline_is_agent(&other, "r1", 3));
        assert!(!cmdline_is_agent(b"", "r1", 3));
        // This test process is no agent.
        assert!(!is_agent_process(std::process::id(), "r1", 3));
    }

    #[test]
    fn policies_apply_to_the_calling_thread() {
        // On a thread of its own, so the test harness is untouched.
        std::thread::spawn(|| {
            Scheduling::Batch
                .apply()
                .expect("SCHED_BATCH is unprivileged");
            let (policy, _) = policy_of(0).expect("query");
            assert_eq!(policy, libc::SCHED_BATCH);
            Scheduling::Normal
                .apply()
                .expect("normal leaves the policy");
            assert_eq!(policy_of(0).expect("query").0, libc::SCHED_BATCH);
            match Scheduling::Fifo.apply() {
                Ok(()) => {
                    assert!(fifo_permitted().is_ok());
                    assert_eq!(
                        policy_of(0).expect("query"),
                        (libc::SCHED_FIFO, AGENT_PRIORITY_MIN)
                    );
                    let mut k = Kernel;
                    // SAFETY: gettid has no preconditions.
                    let tid = unsafe { libc::gettid() } as u32;
                    k.set(tid, 7).expect("raise own priority");
                    assert_eq!(policy_of(0).expect("query"), (libc::SCHED_FIFO, 7));
                    leave_realtime().expect("always permitted");
                    assert_eq!(policy_of(0).expect("query").0, libc::SCHED_OTHER);
                }
                Err(e) => {
                    assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}");
                    assert!(fifo_permitted().is_err());
                }
            }
        })
        .join()
        .expect("thread");
    }

    #[test]
    fn parent_pid_of_a_stat_line_with_a_tricky_name() {
        assert_eq!(parent_in_stat("42 (a) b (c)) S 7 42 42 0"), Some(7));
        assert_eq!(parent_in_stat("42 (swarm-agent) R 1234 1 1"), Some(1234));
        assert_eq!(parent_in_stat("garbage"), None);
    }

    #[test]
    fn children_of_this_process_include_a_child_it_started() {
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .expect("start sleep");
        let kids = children_of(std::process::id());
        let _ = child.kill();
        let _ = child.wait();
        assert!(kids.contains(&child.id()), "{kids:?} lacks {}", child.id());
    }
}
