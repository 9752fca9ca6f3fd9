//! What one lockstep round costs over Zenoh with no swarm in it: the floor
//! under `swarm bench lockstep --transport zenoh` (docs/speed.md, "Over
//! Zenoh").
//!
//! `cargo run --release -p swarm-zenoh --example zenoh_fanout -- [K] [ROUNDS]`
//!
//! The parent opens a peer session listening on a loopback port (as the
//! coordinator does) and starts K copies of itself, each a client session
//! connected to it (as the agents are by default). Per round the parent
//! puts one broadcast of the swarm's size (`32 + 96 K` bytes) on
//! `floor/state`; each child's subscriber callback hands it to the child's
//! main thread through a mutex and condition variable (as the agent's
//! board does), and the main thread puts one plan-sized reply (504 bytes)
//! on `floor/plan/<i>`; the round ends when the parent's callback has
//! counted K replies and woken the parent's thread. The transport's own
//! session settings (`Settings::zenoh_config`) and publishers (express,
//! blocking on congestion); no authentication tags,
//! no validation, no neighbour plans, no solving: Zenoh's part alone.
//!
//! Printed: the round's mean wall time and the CPU time (user + system, all
//! threads, every process) per round, over the timed rounds only (each
//! child reports its own CPU time between its first timed broadcast and
//! the last). Compare with `swarm bench lockstep --transport zenoh` at the
//! same n, run in the same minutes: the swarm's Zenoh step can never be
//! cheaper than this round. Linux only.

use std::process::{Child, Command};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use swarm_ipc::ZenohMode;
use swarm_zenoh::{RunKey, Settings};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Config, Wait};

/// A plan's size on the wire (`swarm_ipc::PlanMsg`).
const PLAN_BYTES: usize = 504;
/// Rounds run before the timed ones (sessions settle, routes are declared).
const WARMUP: u64 = 200;
/// A broadcast whose first word is this ends the children.
const QUIT: u64 = u64::MAX;
/// The first word of the connecting rounds (each attempt its own word, so
/// a late reply to one is not counted in the next).
const CONNECT: u64 = 1 << 62;

/// The transport's own session configuration ([`Settings::zenoh_config`]).
fn config(mode: ZenohMode, listen: &[String], connect: &[String]) -> Result<Config, String> {
    Settings {
        mode,
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        key: RunKey::from_bytes([0; 16]),
    }
    .zenoh_config()
    .map_err(|e| e.to_string())
}

/// User + system time of this process (every thread) so far.
fn cpu_time() -> Duration {
    // SAFETY: a zeroed rusage is valid; getrusage fills it.
    let mut u: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: `u` is a valid out-pointer for the call.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let t = |v: libc::timeval| Duration::new(v.tv_sec as u64, v.tv_usec as u32 * 1000);
    t(u.ru_utime) + t(u.ru_stime)
}

/// The newest word received and whether it is unread (a child's board).
type Board = Arc<(Mutex<Option<u64>>, Condvar)>;

fn child(i: usize, endpoint: &str) -> Result<(), String> {
    let session = zenoh::open(config(ZenohMode::Client, &[], &[endpoint.to_string()])?)
        .wait()
        .map_err(|e| e.to_string())?;
    let board: Board = Arc::new((Mutex::new(None), Condvar::new()));
    let b = board.clone();
    let _sub = session
        .declare_subscriber("floor/state")
        .callback(move |s: Sample| {
            let bytes = s.payload().to_bytes();
            let word = bytes
                .get(..8)
                .and_then(|w| w.try_into().ok())
                .map(u64::from_le_bytes);
            if let Some(w) = word {
                if let Ok(mut g) = b.0.lock() {
                    *g = Some(w);
                }
                b.1.notify_all();
            }
        })
        .wait()
        .map_err(|e| e.to_string())?;
    let publisher = session
        .declare_publisher(format!("floor/plan/{i}"))
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| e.to_string())?;
    let mut reply = vec![0u8; PLAN_BYTES];
    let mut cpu_start = None;
    loop {
        let word = {
            let mut g = board.0.lock().map_err(|e| e.to_string())?;
            loop {
                if let Some(w) = g.take() {
                    break w;
                }
                g = board
                    .1
                    .wait_timeout(g, Duration::from_secs(30))
                    .map_err(|e| e.to_string())?
                    .0;
            }
        };
        if word == WARMUP {
            cpu_start = Some(cpu_time());
        }
        let report = word == QUIT;
        let cpu_ns = match (report, cpu_start) {
            (true, Some(t0)) => (cpu_time() - t0).as_nanos() as u64,
            _ => 0,
        };
        reply[..8].copy_from_slice(&word.to_le_bytes());
        reply[8..16].copy_from_slice(&u64::from(report).to_le_bytes());
        reply[16..24].copy_from_slice(&cpu_ns.to_le_bytes());
        publisher
            .put(reply.clone())
            .wait()
            .map_err(|e| e.to_string())?;
        if report {
            // Let the reply leave before the session closes.
            std::thread::sleep(Duration::from_millis(200));
            return Ok(());
        }
    }
}

struct Counts {
    /// The round whose replies are counted (a late reply to an earlier
    /// round is not).
    round: AtomicU64,
    replies: AtomicU64,
    child_cpu_ns: AtomicU64,
    reports: AtomicU64,
}

fn parent(k: usize, rounds: u64) -> Result<(), String> {
    let port = 17000 + (std::process::id() % 20000) as u16;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let session = zenoh::open(config(
        ZenohMode::Peer,
        std::slice::from_ref(&endpoint),
        &[],
    )?)
    .wait()
    .map_err(|e| e.to_string())?;
    let counts = Arc::new(Counts {
        round: AtomicU64::new(0),
        replies: AtomicU64::new(0),
        child_cpu_ns: AtomicU64::new(0),
        reports: AtomicU64::new(0),
    });
    let done: Arc<(Mutex<bool>, Condvar)> = Arc::new((Mutex::new(false), Condvar::new()));
    let (c, d) = (counts.clone(), done.clone());
    let target = k as u64;
    let _sub = session
        .declare_subscriber("floor/plan/*")
        .callback(move |s: Sample| {
            let bytes = s.payload().to_bytes();
            let word = |r: core::ops::Range<usize>| {
                bytes
                    .get(r)
                    .and_then(|w| w.try_into().ok())
                    .map(u64::from_le_bytes)
                    .unwrap_or(0)
            };
            if word(0..8) != c.round.load(Ordering::SeqCst) {
                return;
            }
            if word(8..16) == 1 {
                c.child_cpu_ns.fetch_add(word(16..24), Ordering::SeqCst);
                c.reports.fetch_add(1, Ordering::SeqCst);
            }
            if c.replies.fetch_add(1, Ordering::SeqCst) + 1 == target {
                if let Ok(mut g) = d.0.lock() {
                    *g = true;
                }
                d.1.notify_all();
            }
        })
        .wait()
        .map_err(|e| e.to_string())?;
    let publisher = session
        .declare_publisher("floor/state")
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| e.to_string())?;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut children: Vec<Child> = (0..k)
        .map(|i| {
            Command::new(&exe)
                .args(["--child", &i.to_string(), &endpoint])
                .spawn()
                .map_err(|e| e.to_string())
        })
        .collect::<Result<_, _>>()?;
    let mut broadcast = vec![0u8; 32 + 96 * k];
    let mut round = |word: u64, wait: Duration| -> Result<bool, String> {
        counts.round.store(word, Ordering::SeqCst);
        counts.replies.store(0, Ordering::SeqCst);
        *done.0.lock().map_err(|e| e.to_string())? = false;
        broadcast[..8].copy_from_slice(&word.to_le_bytes());
        publisher
            .put(broadcast.clone())
            .wait()
            .map_err(|e| e.to_string())?;
        let g = done.0.lock().map_err(|e| e.to_string())?;
        let (g, _) = done
            .1
            .wait_timeout_while(g, wait, |all| !*all)
            .map_err(|e| e.to_string())?;
        Ok(*g)
    };
    // Until every child's subscription has reached the parent, a round
    // comes back short: repeat until one is complete.
    let t_connect = Instant::now();
    let mut attempt = CONNECT;
    while !round(attempt, Duration::from_millis(200))? {
        attempt += 1;
        if t_connect.elapsed() > Duration::from_secs(60) {
            return Err(format!("the {k} children did not all answer within 60 s"));
        }
    }
    for w in 1..WARMUP {
        if !round(w, Duration::from_secs(10))? {
            return Err(format!("warm-up round {w} came back short"));
        }
    }
    let (t0, cpu0) = (Instant::now(), cpu_time());
    for w in WARMUP..WARMUP + rounds {
        if !round(w, Duration::from_secs(10))? {
            return Err(format!("round {w} came back short"));
        }
    }
    let (wall, parent_cpu) = (t0.elapsed(), cpu_time() - cpu0);
    // The quit round carries each child's CPU time back.
    round(QUIT, Duration::from_secs(10))?;
    for ch in &mut children {
        let _ = ch.wait();
    }
    let reports = counts.reports.load(Ordering::SeqCst);
    let child_cpu = Duration::from_nanos(counts.child_cpu_ns.load(Ordering::SeqCst));
    let per = |d: Duration| d.as_secs_f64() * 1e6 / rounds as f64;
    println!(
        "K = {k}, {rounds} rounds: wall {:.1} us/round; CPU {:.1} us/round \
         (parent {:.1}, children {:.1}; {reports} of {k} children reported)",
        per(wall),
        per(parent_cpu + child_cpu),
        per(parent_cpu),
        per(child_cpu),
    );
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = if args.first().map(String::as_str) == Some("--child") {
        match (args.get(1).and_then(|a| a.parse().ok()), args.get(2)) {
            (Some(i), Some(e)) => child(i, e),
            _ => Err("usage: --child I ENDPOINT".into()),
        }
    } else {
        let k = args.first().and_then(|a| a.parse().ok()).unwrap_or(20);
        let rounds = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(2000);
        if !(1..=256).contains(&k) || rounds == 0 {
            eprintln!("K must be 1..=256 and ROUNDS at least 1");
            std::process::exit(2);
        }
        parent(k, rounds)
    };
    if let Err(e) = result {
        eprintln!("zenoh_fanout: {e}");
        std::process::exit(1);
    }
}
