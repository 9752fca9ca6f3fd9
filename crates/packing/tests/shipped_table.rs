//! (d) The shipped table `data/ssp_reference.csv` at the repository root.

use std::path::PathBuf;
use swarm_packing::{load_published, parse_reference_csv, Provenance};

fn read(rel: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&p)
        .unwrap_or_else(|e| panic!("{} is required by this test: {e}", p.display()))
}

#[test]
fn shipped_reference_table_is_complete_and_consistent() {
    let rows = parse_reference_csv(&read("../../data/ssp_reference.csv")).unwrap();
    let published = load_published(&read("../../data/ssp_density.csv")).unwrap();
    let ns: Vec<usize> = rows.iter().map(|r| r.n).collect();
    assert_eq!(
        ns,
        (1..=200).collect::<Vec<_>>(),
        "every n in 1..=200 exactly once, in order"
    );
    for r in &rows {
        match published.iter().find(|p| p.n == r.n) {
            Some(p) => {
                assert_eq!(r.provenance, Provenance::Published, "n={}", r.n);
                assert_eq!(r.density, p.density, "n={}: published density changed", r.n);
                assert_eq!(r.radius, p.radius, "n={}", r.n);
            }
            None => {
                assert_eq!(r.provenance, Provenance::Computed, "n={}", r.n);
                assert!(
                    r.density > 0.0 && r.density < 0.75,
                    "n={}: {}",
                    r.n,
                    r.density
                );
                let rad = r
                    .radius
                    .expect("computed rows carry their certified radius");
                let d = r.n as f64 * rad.powi(3);
                assert!(
                    (d - r.density).abs() <= 1e-12 * d,
                    "n={}: density != n r^3",
                    r.n
                );
                assert!(r
                    .source
                    .starts_with("computed by swarm-packing ssp-reference"));
            }
        }
    }
    // r_opt(n) >= r_opt(n+1) (drop a sphere); the builder enforces it between
    // consecutive computed rows (up to the few-ulp safety shrink of certify).
    for w in rows.windows(2) {
        if let (Provenance::Computed, Provenance::Computed, Some(a), Some(b)) =
            (w[0].provenance, w[1].provenance, w[0].radius, w[1].radius)
        {
            assert!(
                a >= b * (1.0 - 1e-12),
                "radius increases from n={} to n={}",
                w[0].n,
                w[1].n
            );
        }
    }
}
