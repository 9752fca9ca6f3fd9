//! Helpers shared by the packing crate's integration tests.

use std::path::PathBuf;

/// The published best-known densities, `data/ssp_density.csv`.
pub fn published_csv() -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/ssp_density.csv");
    std::fs::read_to_string(&p).unwrap_or_else(|e| {
        panic!(
            "the published table {} is required by this test: {e}",
            p.display()
        )
    })
}
