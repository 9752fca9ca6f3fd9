//! What one new neighbour connection costs an agent: a plan reader
//! (`AgentPorts::open_plan_reader`; wake-ups need no port since the wake board)
//! in a run of `n` agents whose ports all exist, on the tmpfs base every
//! `swarm run` uses. A measurement, not a test:
//!
//! `cargo run --release -p swarm-ipc --example connect_cost -- [N] [--scan-on-open]`
//!
//! `--scan-on-open` restores iceoryx2's default dead-node scan on every
//! service open, which the run namespaces turn off.

use std::time::Instant;
use swarm_ipc::{namespace::FAST_ROOT_BASE, AgentPorts, CoordinatorPorts, RunNamespace};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scan = args.iter().any(|a| a == "--scan-on-open");
    let n: usize = match args.iter().find(|a| !a.starts_with("--")) {
        Some(v) => v
            .parse()
            .map_err(|_| format!("invalid N {v:?}: expected 2..=256"))?,
        None => 30,
    };
    if !(2..=256).contains(&n) {
        return Err(format!("invalid N {n}: expected 2..=256").into());
    }
    let ns = RunNamespace::with_base(
        &format!("connect-cost-{}", std::process::id()),
        FAST_ROOT_BASE,
    )?
    .with_scan_on_open(scan);
    let result = (|| -> Result<(), Box<dyn std::error::Error>> {
        let _coordinator = CoordinatorPorts::create(&ns, n)?;
        let mut me = AgentPorts::open(&ns, 0, n)?;
        let _others: Vec<AgentPorts> = (1..n)
            .map(|i| AgentPorts::open(&ns, i, n))
            .collect::<Result<_, _>>()?;
        let t = Instant::now();
        // What an agent does for a new neighbour: a reader of its plans
        // (wake-ups need no port: the run's wake board reaches everyone).
        for j in 1..n {
            me.open_plan_reader(j)?;
        }
        let first = t.elapsed() / (n as u32 - 1);
        for j in 1..n {
            me.close_plan_reader(j);
        }
        let t = Instant::now();
        for j in 1..n {
            me.open_plan_reader(j)?;
        }
        let again = t.elapsed() / (n as u32 - 1);
        println!(
            "n = {n}, dead-node scan on open: {}: first connection {first:?} \
             (plan reader), re-connection {again:?}",
            if scan { "on" } else { "off" }
        );
        Ok(())
    })();
    let _ = ns.remove_files();
    result
}
