//! Optimiser vs published values, with the table's start schedule:
//! `cargo run --release -p swarm-packing --example compare -- PUBLISHED.csv STARTS HOPS SEED`
//! (starts = STARTS for n <= 40, ceil(STARTS*40/n) >= 8 beyond, as ssp-reference).
use swarm_packing::{load_published, pack, PackOptions, StartSchedule};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let text = std::fs::read_to_string(&a[0]).expect("read published CSV");
    let starts: usize = a[1].parse().expect("starts");
    let hops: usize = a[2].parse().expect("hops");
    let seed: u64 = a[3].parse().expect("seed");
    let sched = StartSchedule {
        base: starts,
        full_until: 40,
        min: 8.min(starts),
    };
    let rows = load_published(&text).expect("parse published CSV");
    let rows: Vec<_> = rows.into_iter().filter(|r| r.n >= 2).collect();
    let out = std::sync::Mutex::new(Vec::new());
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(r) = rows.get(k) else { break };
                let o = PackOptions {
                    starts: sched.starts(r.n),
                    hops,
                    seed,
                    ..PackOptions::default()
                };
                let t = std::time::Instant::now();
                let p = pack(r.n, &o).expect("pack");
                p.verify().expect("verify");
                let line = format!(
                    "| {} | {} | {:.9} | {} | {:.6} | {:+.3e} | {:.1}s |",
                    r.n,
                    r.radius.map_or("-".into(), |v| format!("{v}")),
                    p.radius,
                    r.density,
                    p.density(),
                    p.density() / r.density - 1.0,
                    t.elapsed().as_secs_f64()
                );
                out.lock().expect("lock").push((r.n, line));
            });
        }
    });
    let mut v = out.into_inner().expect("lock");
    v.sort();
    println!("| n | published r | our r | published density | our density | rel. gap | time |");
    println!("|---|---|---|---|---|---|---|");
    for (_, l) in v {
        println!("{l}");
    }
}
