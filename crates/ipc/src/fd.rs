//! File-descriptor limit.

use std::io;

/// Raises this process's soft `RLIMIT_NOFILE` to its hard limit and returns
/// the new soft limit. iceoryx2 needs file descriptors per port and per
/// connection: a coordinator of 150 agents holds ~1700, more than the usual
/// soft limit of 1024 (creation then fails with `UnableToCreatePortTag`).
/// Call it at the start of every process of a large run. Never lowers the limit.
pub fn raise_fd_limit() -> io::Result<u64> {
    let lim = nofile()?;
    if lim.rlim_cur >= lim.rlim_max {
        return Ok(lim.rlim_cur);
    }
    let want = libc::rlimit {
        rlim_cur: lim.rlim_max,
        rlim_max: lim.rlim_max,
    };
    // SAFETY: setrlimit only reads the struct we pass.
    if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &want) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(lim.rlim_max)
}

/// This process's `RLIMIT_NOFILE` (soft and hard).
fn nofile() -> io::Result<libc::rlimit> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit only writes the struct we pass.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok(lim)
}

/// The current soft `RLIMIT_NOFILE`.
pub fn fd_limit() -> io::Result<u64> {
    Ok(nofile()?.rlim_cur)
}

/// File descriptors the coordinator of `n` agents needs: measured 17 + 6 n
/// (77 at n = 10, 257 at n = 40, 917 at n = 150: `ls /proc/PID/fd` of a
/// live `swarm run`, 2026-12-17), plus a margin of 15 for log files and
/// the clean-up scans. The largest process of a run: an agent needs
/// 19 + 5 per neighbour it reads (124 at 21 neighbours in a packed n = 150
/// swarm); one that runs out reads fewer neighbours (they are held still
/// in its problem, counted in `summary.json`'s `degraded_plans`).
pub const fn coordinator_fd_need(n: usize) -> u64 {
    32 + 6 * n as u64
}

/// The hard `RLIMIT_NOFILE` (what [`raise_fd_limit`] can raise the soft
/// limit to).
pub fn fd_hard_limit() -> io::Result<u64> {
    Ok(nofile()?.rlim_max)
}

/// Whether a run of `n` agents fits this process's descriptor limit (its
/// children inherit it); `Err` says how many are needed and what to raise.
pub fn check_fd_budget(n: usize) -> Result<(), String> {
    let need = coordinator_fd_need(n);
    let hard = fd_hard_limit().map_err(|e| format!("cannot read RLIMIT_NOFILE: {e}"))?;
    if hard >= need {
        return Ok(());
    }
    Err(format!(
        "a run of {n} agents needs about {need} open files in its coordinator (32 + 6 per agent), \
         but this process may open at most {hard} (RLIMIT_NOFILE, hard limit {hard}): \
         raise it (e.g. `ulimit -n {need}`; beyond the hard limit as root or in \
         /etc/security/limits.conf) or run at most {} agents",
        hard.saturating_sub(32) / 6
    ))
}
