//! The shape of the best packing the optimiser finds for n spheres in a
//! sphere, in the units of `tools/packed_structure.py`: its density, its
//! second moment `sum_i |c_i - b|^2 / (n nn^2)` and its largest radius
//! `max_i |c_i - b| / nn` (b the barycentre, nn the median nearest-neighbour
//! distance), to set a swarm's final arrangement beside
//! (`docs/decisions.md`, "A round surface").
//!
//! ```text
//! cargo run --release -p swarm-packing --example optimal_shape -- 10 20 30
//! ```

use swarm_packing::{pack, PackOptions};

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn main() -> std::process::ExitCode {
    let mut sizes = Vec::new();
    for a in std::env::args().skip(1) {
        match a.parse::<usize>() {
            Ok(n) if n >= 2 => sizes.push(n),
            _ => {
                eprintln!("error: swarm size {a:?} is not an integer >= 2");
                return std::process::ExitCode::from(2);
            }
        }
    }
    println!("n,density,moment,r_max_over_nn");
    for n in sizes {
        let opts = PackOptions {
            starts: 32,
            seed: 1,
            ..PackOptions::default()
        };
        let p = match pack(n, &opts) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("error: n = {n}: {e}");
                return std::process::ExitCode::from(1);
            }
        };
        let c = &p.centres;
        let mut b = [0.0; 3];
        for x in c {
            for m in 0..3 {
                b[m] += x[m] / n as f64;
            }
        }
        let mut nn: Vec<f64> = (0..n)
            .map(|i| {
                (0..n)
                    .filter(|&j| j != i)
                    .map(|j| dist(&c[i], &c[j]))
                    .fold(f64::INFINITY, f64::min)
            })
            .collect();
        nn.sort_by(f64::total_cmp);
        // The median as tools/packed_structure.py takes it (statistics.median).
        let med = if n % 2 == 1 {
            nn[n / 2]
        } else {
            0.5 * (nn[n / 2 - 1] + nn[n / 2])
        };
        let moment = c.iter().map(|x| dist(x, &b).powi(2)).sum::<f64>() / (n as f64 * med * med);
        let r_max = c.iter().map(|x| dist(x, &b)).fold(0.0, f64::max) / med;
        println!("{n},{:.5},{moment:.4},{r_max:.4}", p.density());
    }
    std::process::ExitCode::SUCCESS
}
