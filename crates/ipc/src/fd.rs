//! File-descriptor limit.

use std::io;

/// Raises this process's soft `RLIMIT_NOFILE` to its hard limit and returns
/// the new soft limit. iceoryx2 needs file descriptors per port and per
/// connection: a coordinator of 150 agents holds ~1700, more than the usual
/// soft limit of 1024 (creation then fails with `UnableToCreatePortTag`).
/// Call it at the start of every process of a large run. Never lowers the limit.
pub fn raise_fd_limit() -> io::Result<u64> {
    // SAFETY: getrlimit/setrlimit only read/write the struct we pass.
    unsafe {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 {
            return Err(io::Error::last_os_error());
        }
        if lim.rlim_cur < lim.rlim_max {
            let want = libc::rlimit {
                rlim_cur: lim.rlim_max,
                rlim_max: lim.rlim_max,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &want) != 0 {
                return Err(io::Error::last_os_error());
            }
            lim.rlim_cur = lim.rlim_max;
        }
        Ok(lim.rlim_cur)
    }
}

/// The current soft `RLIMIT_NOFILE`.
pub fn fd_limit() -> io::Result<u64> {
    // SAFETY: as above.
    unsafe {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 {
            return Err(io::Error::last_os_error());
        }
        Ok(lim.rlim_cur)
    }
}
