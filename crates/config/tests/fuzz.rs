//! Fuzzing the configuration loader: arbitrary TOML text and arbitrary
//! `--set key=value` pairs never panic; every refusal is a `ConfigError`
//! value whose message names something. Case count: `SWARM_FUZZ_CASES`
//! (default 3000 here; the fuzz command uses 100000, see README).

use proptest::prelude::*;
use swarm_config::Config;

fn cases() -> u32 {
    std::env::var("SWARM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000)
}

const KEYS: &[&str] = &[
    "agents",
    "seed",
    "duration_s",
    "strategy",
    "policy",
    "solver",
    "clock",
    "frame_length",
    "vbar",
    "wbar",
    "dbar",
    "dlow",
    "r_cl",
    "horizon",
    "dt",
    "phi_max",
    "theta_max",
    "psi_max",
    "lower_index",
    "far_field",
    "far_field_weight",
    "solve_order",
    "init_pitch",
    "init_half_width",
    "bogus",
    "",
];

fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:?}")),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        "[a-z\\-]{0,12}".prop_map(|s| format!("\"{s}\"")),
        Just("\"dsmpc\"".to_string()),
        Just("\"full\"".to_string()),
        Just("[1, 2]".to_string()),
        Just("{ a = 1 }".to_string()),
        "\\PC{0,8}",
    ]
}

fn toml_text() -> impl Strategy<Value = String> {
    prop::collection::vec((prop::sample::select(KEYS), value()), 0..8).prop_map(|kv| {
        kv.into_iter()
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn toml_loader_never_panics(text in prop_oneof![toml_text(), "\\PC{0,64}"]) {
        match Config::from_toml_str(&text, "fuzz.toml") {
            Ok(cfg) => {
                if let Err(e) = cfg.validate() {
                    prop_assert!(!e.to_string().is_empty());
                }
            }
            Err(e) => prop_assert!(e.to_string().contains("fuzz.toml")),
        }
    }

    #[test]
    fn set_never_panics(key in prop::sample::select(KEYS), v in value()) {
        let mut cfg = Config::default();
        match cfg.set(key, v.trim_matches('"')) {
            Ok(()) => { let _ = cfg.validate(); }
            Err(e) => prop_assert!(e.to_string().contains(key) || key.is_empty()),
        }
    }
}

/// A start cube so wide that its grid has more points than a usize holds
/// (found by `set_never_panics`): `validate` answers instead of
/// overflowing in the grid's point count.
#[test]
fn a_start_cube_wider_than_usize_validates_without_overflow() {
    let mut cfg = Config::default();
    cfg.set("init_half_width", "1321123")
        .expect("a finite positive width");
    let _ = cfg.validate();
    cfg.set("init_half_width", "1e300")
        .expect("a finite positive width");
    let _ = cfg.validate();
}
