//! Zenoh's thread pools, from the `ZENOH_RUNTIME` environment variable,
//! checked before Zenoh reads it.
//!
//! Zenoh 1.10 reads `ZENOH_RUNTIME` (RON, e.g. `(rx: (worker_threads: 1))`)
//! the first time a session needs a thread pool, and panics on a value it
//! cannot parse, and Tokio panics on a pool of zero threads. A process of
//! the swarm calls [`check_env`] before it opens a session, so that a bad
//! value is an input error (exit 2) naming the value, not a panic in every
//! process of the run. The grammar checked is Zenoh's own: a tuple of
//! optional pools `app`, `acc`, `tx`, `rx`, `net`, each with optional
//! `worker_threads`, `max_blocking_threads` (both at least 1) and
//! `handover` (another pool's name: this pool's work runs on that one).

use ron::{extensions::Extensions, options::Options};
use serde::Deserialize;

use crate::ZenohError;

/// The environment variable Zenoh reads its thread pools from.
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// Zenoh's thread pools (its `AbstractRuntimeParam`: every pool
/// defaulted, unknown names refused).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Pools {
    #[serde(default)]
    app: Pool,
    #[serde(default)]
    acc: Pool,
    #[serde(default)]
    tx: Pool,
    #[serde(default)]
    rx: Pool,
    #[serde(default)]
    net: Pool,
}

/// One pool's settings (Zenoh's `RuntimeParam`: plain numbers, an optional
/// handover, every field defaulted, unknown fields refused).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct Pool {
    worker_threads: usize,
    max_blocking_threads: usize,
    #[allow(dead_code)] // read only to be checked
    handover: Option<PoolName>,
}

impl Default for Pool {
    /// Any value of at least 1 (Zenoh's own defaults differ by pool; only
    /// the values given are checked).
    fn default() -> Self {
        Pool {
            worker_threads: 1,
            max_blocking_threads: 1,
            handover: None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "lowercase")]
enum PoolName {
    App,
    Acc,
    Tx,
    Rx,
    Net,
}

/// Checks a `ZENOH_RUNTIME` value as Zenoh would read it.
pub fn check(value: &str) -> Result<(), ZenohError> {
    let invalid = |why: String| {
        ZenohError::InvalidSettings(format!("invalid {ZENOH_RUNTIME_ENV} {value:?}: {why}"))
    };
    let pools: Pools = Options::default()
        .with_default_extension(Extensions::IMPLICIT_SOME)
        .from_str(value)
        .map_err(|e| {
            invalid(format!(
                "{e} (expected e.g. '(rx: (worker_threads: 1))', or leave it unset)"
            ))
        })?;
    let named = [
        ("app", &pools.app),
        ("acc", &pools.acc),
        ("tx", &pools.tx),
        ("rx", &pools.rx),
        ("net", &pools.net),
    ];
    for (name, pool) in named {
        for (field, v) in [
            ("worker_threads", pool.worker_threads),
            ("max_blocking_threads", pool.max_blocking_threads),
        ] {
            if v == 0 {
                return Err(invalid(format!("{name}.{field} is 0 (at least 1)")));
            }
        }
    }
    Ok(())
}

/// Checks `ZENOH_RUNTIME` if it is set (unset: Zenoh's defaults).
pub fn check_env() -> Result<(), ZenohError> {
    match std::env::var_os(ZENOH_RUNTIME_ENV) {
        None => Ok(()),
        Some(v) => match v.to_str() {
            Some(s) => check(s),
            None => Err(ZenohError::InvalidSettings(format!(
                "invalid {ZENOH_RUNTIME_ENV} {v:?}: not UTF-8"
            ))),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenohs_own_examples_pass() {
        for ok in [
            "()",
            "(rx: (worker_threads: 1))",
            "(rx: (handover: app), acc: (handover: app), app: (worker_threads: 2), tx: (max_blocking_threads: 1))",
            " ( net : ( worker_threads : 3 ) ) ",
            "(tx: (handover: Some(app)))",
        ] {
            check(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        }
    }

    #[test]
    fn what_would_panic_zenoh_or_tokio_is_an_input_error_naming_the_value() {
        for (bad, says) in [
            ("", "\"\""),
            ("garbage", "garbage"),
            ("(rx: (worker_threads: 0))", "rx.worker_threads is 0"),
            (
                "(tx: (max_blocking_threads: 0))",
                "tx.max_blocking_threads is 0",
            ),
            ("(rx: (workers: 1))", "workers"),
            ("(io: (worker_threads: 1))", "io"),
            ("(rx: (handover: disk))", "disk"),
            ("(rx: (worker_threads: -1))", "-1"),
            ("(rx: Some((worker_threads: 1)))", "Some"),
            ("(rx: (worker_threads: Some(1)))", "Some"),
        ] {
            let e = check(bad).expect_err(bad);
            let text = e.to_string();
            assert!(e.is_invalid_input(), "{bad}: {text}");
            assert!(
                text.contains(ZENOH_RUNTIME_ENV) && text.contains(says),
                "{bad}: {text}"
            );
        }
    }
}
