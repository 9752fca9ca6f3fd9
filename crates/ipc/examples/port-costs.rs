//! Measures what creating services and ports costs (diagnostics).
//! `cargo run --release -p swarm-ipc --example port-costs -- [N] [BASE_DIR]`
use std::time::Instant;
use swarm_ipc::*;

fn main() {
    raise_fd_limit().unwrap();
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let base = std::env::args()
        .nth(2)
        .unwrap_or_else(|| swarm_ipc::namespace::ROOT_BASE.to_string());
    let ns = RunNamespace::with_base(RunNamespace::unique("costs").run_id(), &base).unwrap();
    println!("root path {}", ns.root_path().display());
    let t = Instant::now();
    let coord = CoordinatorPorts::create(&ns, n).unwrap();
    println!(
        "create n={n}: {:?} ({:?}/agent)",
        t.elapsed(),
        t.elapsed() / n as u32
    );
    let t = Instant::now();
    let mut agents: Vec<_> = (0..n)
        .map(|i| AgentPorts::open(&ns, i, n).unwrap())
        .collect();
    println!("open agent: {:?}/agent", t.elapsed() / agents.len() as u32);
    let t = Instant::now();
    let dead = ns.dead_agents();
    println!(
        "dead_agents() with {} live agent nodes: {:?} ({} dead)",
        agents.len(),
        t.elapsed(),
        dead.len()
    );
    let t = Instant::now();
    let mut k = 0;
    for a in agents.iter_mut().skip(1) {
        a.open_plan_reader(0).unwrap();
        k += 1;
    }
    println!("open_plan_reader: {:?}/subscription", t.elapsed() / k);
    let t = Instant::now();
    for a in agents.iter_mut().skip(1) {
        a.close_plan_reader(0);
    }
    println!("unsubscribe: {:?}/subscription", t.elapsed() / k);
    let t = Instant::now();
    drop(agents);
    println!("drop agents: {:?}", t.elapsed());
    let t = Instant::now();
    drop(coord);
    println!("drop coordinator: {:?}", t.elapsed());
    ns.remove_files().unwrap();
}
