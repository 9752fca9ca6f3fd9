//! Tuning helper: `cargo run --release -p swarm-packing --example tune -- STARTS HOPS N...`
//! packs each n and prints radius, density and the time taken.
use std::time::Instant;
use swarm_packing::{pack, PackOptions};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let starts: usize = a[0].parse().expect("starts");
    let hops: usize = a[1].parse().expect("hops");
    for s in &a[2..] {
        let n: usize = s.parse().expect("n");
        let o = PackOptions {
            starts,
            hops,
            ..PackOptions::default()
        };
        let t = Instant::now();
        let p = pack(n, &o).expect("pack");
        p.verify().expect("verify");
        println!(
            "{n} {:.10} {:.6} {:.2}s",
            p.radius,
            p.density(),
            t.elapsed().as_secs_f64()
        );
    }
}
