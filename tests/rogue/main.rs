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
//! `swarm-rogue --run-id ID --agents N [--ipc-base DIR] [--seconds S]`

use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use swarm_ipc::{PlanMsg, RunNamespace, SwarmService, SwarmStateMsg, PLAN_SLOTS};

fn arg(name: &str) -> Option<String> {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|k| a.get(k + 1).cloned())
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
