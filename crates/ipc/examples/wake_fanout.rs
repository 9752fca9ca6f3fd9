//! What it costs the machine to wake K processes once each and let each go
//! back to sleep — a lockstep step's floor when no agent waits for another
//! (every agent woken once by the coordinator, the last one waking it).
//!
//! `cargo run --release -p swarm-ipc --example wake_fanout -- [K] [ROUNDS]`
//!
//! K forked children under `SCHED_BATCH` (as the agents run) sleep in
//! `FUTEX_WAIT` on a word each in a shared mapping; per round the parent
//! bumps and wakes every word, sleeps on its own, and the last child to run
//! wakes it. Printed: the parent's time to issue the K wake-ups and the
//! round's wall time until the last child ran, mean over the rounds. No
//! child does any work: this is the kernel's part alone (system calls,
//! context switches, cross-core wake-ups), with nothing of iceoryx2.
//! Linux only.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

const MAX_K: usize = 256;

#[repr(C)]
struct Shared {
    /// One word per child, 64 bytes apart (no false sharing).
    child: [[AtomicU32; 16]; MAX_K],
    parent: AtomicU32,
    done: AtomicU32,
    quit: AtomicU32,
}

fn futex_wait(w: &AtomicU32, seen: u32) {
    // SAFETY: `w` is a valid u32 in a shared mapping that outlives the call.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            w as *const AtomicU32,
            libc::FUTEX_WAIT,
            seen,
            core::ptr::null::<libc::timespec>(),
        )
    };
}

fn futex_wake(w: &AtomicU32) {
    // SAFETY: as above; FUTEX_WAKE does not touch the word.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            w as *const AtomicU32,
            libc::FUTEX_WAKE,
            i32::MAX,
        )
    };
}

fn child(s: &Shared, i: usize, k: u32) -> ! {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 is this process; `param` is valid for the call.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_BATCH, &param) };
    let w = &s.child[i][0];
    let mut seen = w.load(Ordering::SeqCst);
    loop {
        let now = w.load(Ordering::SeqCst);
        if now == seen {
            futex_wait(w, seen);
            continue;
        }
        seen = now;
        if s.quit.load(Ordering::SeqCst) != 0 {
            // SAFETY: ends the forked child without running the parent's destructors.
            unsafe { libc::_exit(0) };
        }
        if s.done.fetch_add(1, Ordering::SeqCst) + 1 == k {
            s.parent.fetch_add(1, Ordering::SeqCst);
            futex_wake(&s.parent);
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let k: usize = args
        .next()
        .and_then(|a| a.parse().ok())
        .unwrap_or(20)
        .clamp(1, MAX_K);
    let rounds: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(3000);
    // SAFETY: a fresh shared anonymous mapping, zero-filled (all atomics 0).
    let p = unsafe {
        libc::mmap(
            core::ptr::null_mut(),
            core::mem::size_of::<Shared>(),
            libc::PROT_READ | libc::PROT_WRITE,
            libc::MAP_SHARED | libc::MAP_ANONYMOUS,
            -1,
            0,
        )
    };
    assert!(p != libc::MAP_FAILED, "mmap failed");
    // SAFETY: the mapping is large enough, aligned, and zero is a valid Shared.
    let s: &Shared = unsafe { &*(p as *const Shared) };
    let mut pids = Vec::new();
    for i in 0..k {
        // SAFETY: the child only touches the shared mapping and exits with _exit.
        let pid = unsafe { libc::fork() };
        assert!(pid >= 0, "fork failed");
        if pid == 0 {
            child(s, i, k as u32);
        }
        pids.push(pid);
    }
    std::thread::sleep(Duration::from_millis(200));
    let (mut wake, mut all) = (Duration::ZERO, Duration::ZERO);
    for _ in 0..rounds {
        s.done.store(0, Ordering::SeqCst);
        let seen = s.parent.load(Ordering::SeqCst);
        let t0 = Instant::now();
        for c in &s.child[..k] {
            c[0].fetch_add(1, Ordering::SeqCst);
            futex_wake(&c[0]);
        }
        let t1 = Instant::now();
        while s.parent.load(Ordering::SeqCst) == seen {
            futex_wait(&s.parent, seen);
        }
        let t2 = Instant::now();
        wake += t1 - t0;
        all += t2 - t0;
    }
    s.quit.store(1, Ordering::SeqCst);
    for c in &s.child[..k] {
        c[0].fetch_add(1, Ordering::SeqCst);
        futex_wake(&c[0]);
    }
    for pid in pids {
        let mut st = 0;
        // SAFETY: waiting for our own child.
        unsafe { libc::waitpid(pid, &mut st, 0) };
    }
    let per = |d: Duration| d.as_secs_f64() * 1e6 / rounds as f64;
    println!(
        "K = {k}, {rounds} rounds: issuing the wake-ups {:.1} us, until the last child ran {:.1} us \
         ({:.1} us of wall time per process woken)",
        per(wake),
        per(all),
        per(all) / k as f64
    );
}
