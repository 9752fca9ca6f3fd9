//! (a) The optimiser against published best-known values, small start counts.

mod common;

use swarm_packing::{load_published, pack, PackOptions};

/// Half a unit in the last printed decimal of a number written as `s`.
fn half_ulp(s: &str) -> f64 {
    let dec = s.split('.').nth(1).map_or(0, |f| f.len());
    0.5 * 10f64.powi(-(dec as i32))
}

/// Upper bound on the true published density, allowing for the rounding of
/// the printed radius and density: the tighter of the two.
fn published_upper(n: usize, radius: Option<&str>, density: &str) -> f64 {
    let d: f64 = density.parse().unwrap();
    let mut ub = d + half_ulp(density);
    if let Some(r) = radius.filter(|r| !r.is_empty()) {
        let rv: f64 = r.parse().unwrap();
        ub = ub.min(n as f64 * (rv + half_ulp(r)).powi(3));
    }
    ub
}

#[test]
fn optimiser_matches_published_small_n_and_33() {
    let text = common::published_csv();
    let rows = load_published(&text).unwrap();
    // Raw radius/density strings (fields 2 and 3 never contain commas).
    let raw: Vec<(usize, String, String)> = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.splitn(4, ',').collect();
            (f[0].parse().unwrap(), f[1].to_string(), f[2].to_string())
        })
        .collect();
    let opts = PackOptions {
        starts: 8,
        hops: 4,
        seed: 0,
        ..PackOptions::default()
    };
    let mut report = Vec::new();
    for n in (2..=12).chain([33]) {
        let row = rows.iter().find(|r| r.n == n).expect("published row");
        let (_, rs, ds) = raw.iter().find(|r| r.0 == n).unwrap();
        let p = pack(n, &opts).unwrap();
        assert_eq!(p.n, n);
        assert_eq!(
            p.verify(),
            Ok(()),
            "n={n}: returned packing does not verify"
        );
        let d = p.density();
        let upper = published_upper(n, Some(rs), ds);
        report.push(format!(
            "n={n} ours={d:.9} published={} gap={:+.2e}",
            row.density,
            d / row.density - 1.0
        ));
        assert!(
            d <= upper * (1.0 + 1e-9),
            "n={n}: density {d} above the published {} (upper bound {upper})",
            row.density
        );
        assert!(
            d >= 0.98 * row.density,
            "n={n}: density {d} more than 2% below the published {}",
            row.density
        );
    }
    eprintln!("{}", report.join("\n"));
}
