//! Round-trip cost of waking another process with an iceoryx2 event and
//! with the run's wake board (`swarm_ipc::WakeBoard`, what the swarm
//! uses), against the kernel's floor (a pipe), measured in one run.
//! `cargo run --release -p swarm-ipc --example wake_cost -- [ROUND_TRIPS]`
use std::io::{Read, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2_bb_posix::file_descriptor::FileDescriptorBased;

/// Waits like `swarm_ipc` does: drain without blocking, else ppoll the
/// listener's socket, then drain (no socket mode toggles).
fn poll_wait(l: &Listener<ipc::Service>, timeout: Duration) -> u64 {
    let mut got = l.try_wait(|_| ()).unwrap();
    if got > 0 {
        return got;
    }
    // SAFETY: the descriptor stays owned by the listener; we only poll it.
    let fd = unsafe { l.file_descriptor().native_handle() };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    got = l.try_wait(|_| ()).unwrap();
    got
}

fn arg(i: usize) -> Option<String> {
    std::env::args().nth(i)
}

fn event_pair<S: iceoryx2::service::Service>(
    node: &Node<S>,
    me: &str,
    other: &str,
) -> (
    iceoryx2::port::listener::Listener<S>,
    iceoryx2::port::notifier::Notifier<S>,
) {
    let l = node
        .service_builder(&ServiceName::new(me).unwrap())
        .event()
        .open_or_create()
        .unwrap()
        .listener_builder()
        .create()
        .unwrap();
    let n = node
        .service_builder(&ServiceName::new(other).unwrap())
        .event()
        .open_or_create()
        .unwrap()
        .notifier_builder()
        .create()
        .unwrap();
    (l, n)
}

/// The echo side: answers every wake-up until a wait comes back empty.
fn echo(mut wait: impl FnMut() -> u64, mut answer: impl FnMut()) {
    while wait() > 0 {
        answer();
    }
}

/// `trips` round trips against an echo child started in `mode`: wake it
/// with `ping`, wait for its answer with `wait`. Returns the mean round
/// trip and this side's mean CPU time per round trip.
fn round_trips(
    trips: usize,
    tag: &str,
    mode: &str,
    mut ping: impl FnMut(),
    mut wait: impl FnMut() -> u64,
) -> (Duration, Duration) {
    let exe = std::env::current_exe().unwrap();
    let mut child = Command::new(&exe)
        .args([&trips.to_string(), "echo", tag, mode])
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let t = Instant::now();
    let c0 = cpu_time();
    for _ in 0..trips {
        ping();
        while wait() == 0 {}
    }
    let r = (t.elapsed() / trips as u32, (cpu_time() - c0) / trips as u32);
    child.wait().unwrap();
    r
}

/// CPU time (user + system) of this process so far.
fn cpu_time() -> Duration {
    // SAFETY: getrusage fills the struct we pass.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let tv = |t: libc::timeval| Duration::new(t.tv_sec as u64, t.tv_usec as u32 * 1000);
    tv(u.ru_utime) + tv(u.ru_stime)
}

fn main() {
    let trips: usize = arg(1).and_then(|s| s.parse().ok()).unwrap_or(20000);
    let role = arg(2).unwrap_or_default();
    // A namespace of its own (the run id is handed to the echo process), so
    // nothing is left in iceoryx2's default one.
    let tag = arg(3).unwrap_or_else(|| format!("wake-cost-{}", std::process::id()));
    let ns = swarm_ipc::RunNamespace::with_base(&tag, swarm_ipc::namespace::FAST_ROOT_BASE)
        .expect("valid run id");
    let node = NodeBuilder::new()
        .config(ns.config())
        .create::<ipc::Service>()
        .unwrap();
    let (ping, pong) = (format!("{tag}/ping"), format!("{tag}/pong"));
    if role == "echo" && arg(4).as_deref() == Some("board") {
        // Agent 1 of a two-agent board: answer by waking agent 0.
        let board = swarm_ipc::WakeBoard::open(&ns, 2).unwrap();
        echo(
            || {
                let end = board.agent_wait(1, Duration::from_secs(2)).unwrap();
                u64::from(end != swarm_ipc::wake_board::SliceEnd::Nothing)
            },
            || {
                board.wake_agents([0]).unwrap();
            },
        );
        return;
    }
    if role == "echo" {
        let (l, n) = event_pair(&node, &ping, &pong);
        // Event round trips: answer every wake-up until a long silence.
        let poll = arg(4).as_deref() == Some("poll");
        echo(
            || {
                if poll {
                    poll_wait(&l, Duration::from_secs(2))
                } else {
                    l.timed_wait(|_| (), Duration::from_secs(2)).unwrap()
                }
            },
            || {
                n.notify().unwrap();
            },
        );
        return;
    }
    if role == "pipe-echo" {
        let mut b = [0u8; 1];
        let (mut i, mut o) = (std::io::stdin(), std::io::stdout());
        while i.read_exact(&mut b).is_ok() {
            o.write_all(&b).unwrap();
            o.flush().unwrap();
        }
        return;
    }
    let exe = std::env::current_exe().unwrap();
    // Pipe floor.
    let mut child = Command::new(&exe)
        .args([&trips.to_string(), "pipe-echo", &tag])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let (mut w, mut r) = (child.stdin.take().unwrap(), child.stdout.take().unwrap());
    let mut b = [1u8; 1];
    let t = Instant::now();
    for _ in 0..trips {
        w.write_all(&b).unwrap();
        r.read_exact(&mut b).unwrap();
    }
    let pipe = t.elapsed() / trips as u32;
    drop(w);
    child.wait().unwrap();
    // iceoryx2 events, waited for with the listener's timed_wait, then
    // with ppoll on its socket.
    let (l, n) = event_pair(&node, &pong, &ping);
    let mut result = Vec::new();
    let mut cpu = Vec::new();
    for mode in ["timed_wait", "poll"] {
        let (rt, c) = round_trips(
            trips,
            &tag,
            mode,
            || {
                n.notify().unwrap();
            },
            || {
                if mode == "poll" {
                    poll_wait(&l, Duration::from_secs(1))
                } else {
                    l.timed_wait(|_| (), Duration::from_secs(1)).unwrap()
                }
            },
        );
        result.push(rt);
        cpu.push(c);
    }
    // The same round trip through a wake board (agent 0 here, 1 the echo).
    let board = swarm_ipc::WakeBoard::create(&ns, 2).unwrap();
    let (rt, c) = round_trips(
        trips,
        &tag,
        "board",
        || {
            board.wake_agents([1]).unwrap();
        },
        || {
            let end = board.agent_wait(0, Duration::from_secs(1)).unwrap();
            u64::from(end != swarm_ipc::wake_board::SliceEnd::Nothing)
        },
    );
    result.push(rt);
    cpu.push(c);
    println!(
        "round trip: wake board (swarm_ipc::WakeBoard) {:?} ({:.2}x pipe, {:.2}x the iceoryx2 event)",
        result[2],
        result[2].as_secs_f64() / pipe.as_secs_f64(),
        result[2].as_secs_f64() / result[0].as_secs_f64()
    );
    println!(
        "CPU time of one side per round trip: wake board {:?}",
        cpu[2]
    );
    drop(board);
    println!(
        "round trip: pipe {pipe:?}, iceoryx2 event with timed_wait {:?} ({:.2}x pipe), with ppoll {:?} ({:.2}x pipe)",
        result[0],
        result[0].as_secs_f64() / pipe.as_secs_f64(),
        result[1],
        result[1].as_secs_f64() / pipe.as_secs_f64()
    );
    println!(
        "CPU time of one side per round trip: timed_wait {:?}, ppoll {:?}",
        cpu[0], cpu[1]
    );
    drop((l, n, node));
    let _ = ns.remove_files();
}
