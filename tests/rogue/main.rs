//! `swarm-rogue`: a fault-injection tool for the reliability tests. It joins
//! a live run's iceoryx2 namespace and tries to publish on every service of
//! the message contract: a second publisher on `swarm/state` and on every
//! `swarm/plan/{i}` (the services allow exactly one, so these must be
//! refused), and the run's wake board, which it uses to send spurious and
//! out-of-range wake-ups (which must change nothing). It prints one JSON
//! line: what was refused and what was accepted.
//!
//! It uses the run's own iceoryx2 service variant ([`swarm_ipc::SwarmService`])
//! and wake board ([`swarm_ipc::WakeBoard`]), as a misbehaving swarm
//! process would.
//!
//! Two more attacks, each instead of the above:
//!
//! * `--hog-readers`: open readers on every `swarm/plan/{i}` (waiting up
//!   to 10 s for the board to exist) until iceoryx2 refuses, and hold them
//!   for `--seconds` (an observer starving the agents' own connections);
//!   prints the readers taken and the refusals (one per board when every
//!   board was filled);
//! * `--scribble`: for `--seconds`, overwrite every plan blackboard's data
//!   segment (`/dev/shm/<prefix>*.blackboard_data`) with random bytes, as
//!   any process of the user can; prints the bytes written.
//!
//! `swarm-rogue --run-id ID --agents N [--ipc-base DIR] [--seconds S] [--hog-readers | --scribble]`

use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use swarm_ipc::{PlanMsg, RunNamespace, SwarmService, SwarmStateMsg, PLAN_SLOTS};

fn arg(name: &str) -> Option<String> {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|k| a.get(k + 1).cloned())
}

fn flag(name: &str) -> bool {
    std::env::args().any(|a| a == name)
}

/// `--hog-readers`: every reader slot of every plan board, held for `secs`.
fn hog_readers(node: &Node<SwarmService>, n: usize, secs: f64) -> std::process::ExitCode {
    let mut held = Vec::new();
    let mut services = Vec::new();
    let mut refused = Vec::new();
    for i in 0..n {
        let name = format!("swarm/plan/{i}");
        // The coordinator may not have created the board yet: wait for it (10 s at most).
        let until = Instant::now() + Duration::from_secs(10);
        let svc = loop {
            let opened = ServiceName::new(&name)
                .ok()
                .map(|s| node.service_builder(&s).blackboard_opener::<u64>().open());
            match opened {
                Some(Ok(svc)) => break Some(svc),
                _ if Instant::now() < until => std::thread::sleep(Duration::from_millis(10)),
                _ => break None,
            }
        };
        let Some(svc) = svc else {
            refused.push(format!("open {name}"));
            continue;
        };
        for _ in 0..4096 {
            match svc.reader_builder().create() {
                Ok(r) => held.push(r),
                Err(e) => {
                    refused.push(format!("reader {name}: {e:?}"));
                    break;
                }
            }
        }
        services.push(svc);
    }
    println!(
        "{{\"readers_held\": {}, \"refused\": {}}}",
        held.len(),
        refused.len()
    );
    use std::io::Write;
    let _ = std::io::stdout().flush();
    std::thread::sleep(Duration::from_secs_f64(secs));
    drop(held);
    drop(services);
    std::process::ExitCode::SUCCESS
}

/// `--scribble`: random bytes over every plan board's data segment for `secs`.
fn scribble(ns: &RunNamespace, secs: f64) -> std::process::ExitCode {
    use std::os::unix::fs::FileExt;
    let prefix = ns.prefix();
    let files: Vec<std::path::PathBuf> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| {
                    let name = p.file_name().unwrap_or_default().to_string_lossy();
                    name.starts_with(&prefix) && name.ends_with(".blackboard_data")
                })
                .collect()
        })
        .unwrap_or_default();
    let mut rng: u64 = 0x9E37_79B9_7F4A_7C15 ^ u64::from(std::process::id());
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    let until = Instant::now() + Duration::from_secs_f64(secs);
    let mut written = 0u64;
    let mut buf = Vec::new();
    while Instant::now() < until {
        for p in &files {
            let Ok(f) = std::fs::OpenOptions::new().write(true).open(p) else {
                continue;
            };
            let len = f.metadata().map(|m| m.len()).unwrap_or(0) as usize;
            buf.clear();
            while buf.len() < len {
                buf.extend_from_slice(&next().to_le_bytes());
            }
            buf.truncate(len);
            if f.write_at(&buf, 0).is_ok() {
                written += len as u64;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    println!(
        "{{\"files\": {}, \"bytes_written\": {written}}}",
        files.len()
    );
    std::process::ExitCode::SUCCESS
}

fn main() -> std::process::ExitCode {
    let Some(run_id) = arg("--run-id") else {
        eprintln!("usage: swarm-rogue --run-id ID --agents N [--ipc-base DIR] [--seconds S]");
        return std::process::ExitCode::from(2);
    };
    let n: usize = arg("--agents").and_then(|s| s.parse().ok()).unwrap_or(2);
    let secs: f64 = arg("--seconds").and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let base =
        arg("--ipc-base").unwrap_or_else(|| swarm_ipc::namespace::FAST_ROOT_BASE.to_string());
    let ns = match RunNamespace::with_base(&run_id, &base) {
        Ok(ns) => ns,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    if flag("--scribble") {
        return scribble(&ns, secs);
    }
    let node = match NodeBuilder::new()
        .config(ns.config())
        .create::<SwarmService>()
    {
        Ok(n) => n,
        Err(e) => {
            eprintln!("error: cannot create a node: {e:?}");
            return std::process::ExitCode::from(1);
        }
    };
    if flag("--hog-readers") {
        return hog_readers(&node, n, secs);
    }
    let mut refused = Vec::new();
    let mut accepted = Vec::new();
    let mut sent = 0u64;
    // A second publisher on the state broadcast.
    match ServiceName::new("swarm/state").ok().map(|s| {
        node.service_builder(&s)
            .publish_subscribe::<SwarmStateMsg>()
            .open()
    }) {
        Some(Ok(svc)) => match svc.publisher_builder().create() {
            Ok(p) => {
                if let Ok(sample) = p.loan_uninit() {
                    let _ = sample.write_payload(SwarmStateMsg::ZERO).send();
                    sent += 1;
                }
                accepted.push("publisher swarm/state".to_string());
            }
            Err(e) => refused.push(format!("publisher swarm/state: {e:?}")),
        },
        Some(Err(e)) => refused.push(format!("open swarm/state: {e:?}")),
        None => {}
    }
    // Second writers on every plan blackboard, each trying every slot.
    for i in 0..n {
        let name = format!("swarm/plan/{i}");
        match ServiceName::new(&name)
            .ok()
            .map(|s| node.service_builder(&s).blackboard_opener::<u64>().open())
        {
            Some(Ok(svc)) => match svc.writer_builder().create() {
                Ok(w) => {
                    let mut bogus = PlanMsg::hello(i as u32);
                    bogus.step = 1;
                    bogus.modes = [99; 8];
                    bogus.pid = std::process::id();
                    for k in 0..PLAN_SLOTS {
                        if let Ok(entry) = w.entry::<PlanMsg>(&k) {
                            entry.update_with_copy(bogus);
                            sent += 1;
                        }
                    }
                    accepted.push(format!("writer {name}"));
                }
                Err(e) => refused.push(format!("writer {name}: {e:?}")),
            },
            Some(Err(e)) => refused.push(format!("open {name}: {e:?}")),
            None => {}
        }
    }
    // The run's wake board: spurious and out-of-range wake-ups of every
    // agent and of the coordinator (in the name of every agent id and beyond).
    let board = match swarm_ipc::WakeBoard::open(&ns, n) {
        Ok(b) => {
            accepted.push(swarm_ipc::WAKE_BOARD.to_string());
            Some(b)
        }
        Err(e) => {
            refused.push(format!("{}: {e}", swarm_ipc::WAKE_BOARD));
            None
        }
    };
    let until = Instant::now() + Duration::from_secs_f64(secs);
    let mut wakes = 0u64;
    let mut tries = 0usize;
    while let Some(b) = board.as_ref().filter(|_| Instant::now() < until) {
        tries += 1;
        // Every bit of every group (agents >= n included), then the
        // coordinator as agent 0..n and as ids no agent has.
        if b.wake_masks(&[u32::MAX; swarm_ipc::wake_board::GROUPS])
            .is_ok()
        {
            wakes += 1;
        }
        let id = [0, 1, 2, 3, n, swarm_ipc::MAX_AGENTS - 1][tries % 6];
        if b.wake_coordinator(id).is_ok() {
            wakes += 1;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    println!(
        "{{\"refused\": {}, \"accepted\": {}, \"samples_sent\": {sent}, \"wakeups_sent\": {wakes}, \"refused_detail\": {:?}}}",
        refused.len(),
        accepted.len(),
        refused
    );
    std::process::ExitCode::SUCCESS
}
