//! Shared helpers: flag parsing, configurations, CSV tables, numbers.

use crate::ExperimentError;
use std::fmt::Write as _;
use std::fs;
use std::path::Path;
use swarm_config::{Config, Strategy};
use swarm_output::Summary;

/// Keys that a study sets itself per run; `--set` may not change them.
const RESERVED_KEYS: &[(&str, &str)] = &[
    ("agents", "--agents / --sizes"),
    ("seed", "--seeds"),
    ("duration_s", "--duration"),
    ("strategy", "--strategies"),
];

/// Parse the `--set KEY=VALUE` flags onto the defaults (the base of every run).
pub(crate) fn base_config(sets: &[String]) -> Result<Config, ExperimentError> {
    let mut cfg = Config::default();
    for s in sets {
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| ExperimentError::Invalid(format!("--set {s:?}: expected KEY=VALUE")))?;
        let (k, v) = (k.trim(), v.trim());
        if let Some((_, flag)) = RESERVED_KEYS.iter().find(|(r, _)| *r == k) {
            return Err(ExperimentError::Invalid(format!(
                "--set {s:?}: `{k}` is set by the experiment itself (use {flag})"
            )));
        }
        cfg.set(k, v)
            .map_err(|e| ExperimentError::Invalid(format!("--set {s:?}: {e}")))?;
    }
    Ok(cfg)
}

/// A validated run configuration.
pub(crate) fn run_config(
    base: &Config,
    agents: usize,
    seed: u64,
    duration: f64,
    strategy: Strategy,
) -> Result<Config, ExperimentError> {
    let mut cfg = base.clone();
    cfg.agents = agents;
    cfg.seed = seed;
    cfg.duration_s = duration;
    cfg.strategy = strategy;
    cfg.validate()
        .map_err(|e| ExperimentError::Invalid(e.to_string()))?;
    Ok(cfg)
}

pub(crate) fn check_seeds(seeds: usize) -> Result<(), ExperimentError> {
    if seeds == 0 {
        return Err(ExperimentError::Invalid(
            "--seeds 0: at least one seed is needed".into(),
        ));
    }
    Ok(())
}

pub(crate) fn check_duration(d: f64) -> Result<(), ExperimentError> {
    if !(d.is_finite() && d > 0.0) {
        return Err(ExperimentError::Invalid(format!(
            "--duration {d}: must be a positive number of seconds"
        )));
    }
    Ok(())
}

/// `--jobs`: `None` = the number of available cores.
pub(crate) fn resolve_jobs(jobs: Option<usize>) -> Result<usize, ExperimentError> {
    match jobs {
        Some(0) => Err(ExperimentError::Invalid(
            "--jobs 0: at least one worker is needed".into(),
        )),
        Some(j) => Ok(j),
        None => Ok(nproc()),
    }
}

/// Split a comma-separated list, dropping empty items.
pub(crate) fn split_list(s: &str) -> Vec<&str> {
    s.split(',')
        .map(str::trim)
        .filter(|x| !x.is_empty())
        .collect()
}

/// `--variants`: `all` (every one of `variants`, in order), or a
/// comma-separated list of distinct names of `variants`, at least one.
pub(crate) fn pick_variants<'a, V>(
    spec: &str,
    variants: &'a [V],
    name: impl Fn(&V) -> &str,
) -> Result<Vec<&'a V>, ExperimentError> {
    let names = split_list(spec);
    let picked: Vec<&'a V> = if names == ["all"] {
        variants.iter().collect()
    } else {
        let mut out: Vec<&'a V> = Vec::new();
        for n in names.iter() {
            let found = variants.iter().find(|x| name(x) == *n).ok_or_else(|| {
                ExperimentError::Invalid(format!(
                    "--variants: unknown variant {n:?} (expected all or some of: {})",
                    variants.iter().map(&name).collect::<Vec<_>>().join(", ")
                ))
            })?;
            if out.iter().any(|x| name(x) == name(found)) {
                return Err(ExperimentError::Invalid(format!(
                    "--variants: {n:?} is listed twice"
                )));
            }
            out.push(found);
        }
        out
    };
    if picked.is_empty() {
        return Err(ExperimentError::Invalid(format!(
            "--variants {spec:?}: no variant given"
        )));
    }
    Ok(picked)
}

/// A variant's own settings on top of `cfg` (a bad one is the study's bug).
pub(crate) fn apply_settings(
    cfg: &mut Config,
    set: &[(&str, &str)],
) -> Result<(), ExperimentError> {
    for (k, v) in set {
        cfg.set(k, v)
            .map_err(|e| ExperimentError::Invalid(format!("internal variant setting: {e}")))?;
    }
    Ok(())
}

/// `--sizes`: a comma-separated list of distinct swarm sizes, at least one.
pub(crate) fn parse_sizes(s: &str) -> Result<Vec<usize>, ExperimentError> {
    let mut sizes = Vec::new();
    for x in split_list(s) {
        let n: usize = x
            .parse()
            .map_err(|_| ExperimentError::Invalid(format!("--sizes: {x:?} is not a swarm size")))?;
        if sizes.contains(&n) {
            return Err(ExperimentError::Invalid(format!(
                "--sizes: {n} is listed twice"
            )));
        }
        sizes.push(n);
    }
    if sizes.is_empty() {
        return Err(ExperimentError::Invalid(format!(
            "--sizes {s:?}: no size given"
        )));
    }
    Ok(sizes)
}

/// Number of cores this process may use.
pub(crate) fn nproc() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Write a file atomically (temporary file, then rename).
pub(crate) fn write_atomic(path: &Path, text: &str) -> Result<(), ExperimentError> {
    let mut tmp = path.as_os_str().to_os_string();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    fs::write(&tmp, text)
        .and_then(|_| fs::rename(&tmp, path))
        .map_err(|e| ExperimentError::Failed(format!("cannot write {}: {e}", path.display())))
}

/// The summary keys in the per-run CSVs, in order.
pub(crate) const SUMMARY_KEYS: &[&str] = &[
    "n_agents",
    "policy",
    "steps",
    "duration_s",
    "mu_a",
    "mu_p",
    "mu_p_opt",
    "mu_p_opt_source",
    "mu_delta",
    "mu_p_time_mean",
    "mu_delta_time_mean",
    "time_to_aggregate_s",
    "cost_j",
    "solve_time_mean_s",
    "solve_time_p50_s",
    "solve_time_p99_s",
    "solve_time_max_s",
    "solves",
    "min_distance_m",
    "nn_distance_median_m",
    "collisions",
    "infeasible_solves",
    "deadline_misses",
    "wall_time_s",
    "wall_time_per_step_s",
];

/// Columns that hold measured times (they differ between two computations
/// of the same run; everything else is determined by the configuration).
pub const MEASURED_COLUMNS: &[&str] = &[
    "solve_time_mean_s",
    "solve_time_p50_s",
    "solve_time_p99_s",
    "solve_time_max_s",
    "wall_time_s",
    "wall_time_per_step_s",
];

fn csv_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::String(s) => csv_text(s),
        other => other.to_string(),
    }
}

/// Quote a CSV text field if needed.
pub(crate) fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `runs_csv` of a study whose runs are `per` seeds of each variant in
/// turn (`variants[k]` names runs `k * per .. (k + 1) * per`), with the
/// columns `variant,seed`, written to `path`.
pub(crate) fn write_variant_runs_csv(
    path: &Path,
    variants: &[&str],
    per: usize,
    planned: &[crate::runner::Planned],
    summaries: &[Summary],
) -> Result<(), ExperimentError> {
    let rows: Vec<(Vec<String>, &Summary)> = planned
        .iter()
        .zip(summaries)
        .enumerate()
        .map(|(i, (p, s))| {
            (
                vec![variants[i / per].to_string(), p.job.cfg.seed.to_string()],
                s,
            )
        })
        .collect();
    write_atomic(path, &runs_csv(&["variant", "seed"], &rows))
}

/// A per-run CSV: `lead` columns given by the caller, then [`SUMMARY_KEYS`].
pub(crate) fn runs_csv(lead: &[&str], rows: &[(Vec<String>, &Summary)]) -> String {
    let mut out = String::new();
    let header: Vec<&str> = lead.iter().chain(SUMMARY_KEYS).copied().collect();
    out.push_str(&header.join(","));
    out.push('\n');
    for (cells, s) in rows {
        let v = serde_json::to_value(s).unwrap_or(serde_json::Value::Null);
        let mut line: Vec<String> = cells.iter().map(|c| csv_text(c)).collect();
        for k in SUMMARY_KEYS {
            line.push(v.get(*k).map(csv_cell).unwrap_or_default());
        }
        out.push_str(&line.join(","));
        out.push('\n');
    }
    out
}

/// An optional number for a CSV cell: empty when absent.
pub(crate) fn csv_opt(x: Option<f64>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

/// Arithmetic mean; `None` when empty.
pub(crate) fn mean(xs: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut s, mut n) = (0.0, 0usize);
    for x in xs {
        s += x;
        n += 1;
    }
    (n > 0).then(|| s / n as f64)
}

/// A number for a Markdown table: 4 significant digits, scientific when small or large.
pub(crate) fn g(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-2..1e4).contains(&a) {
        let s = format!("{x:.3e}");
        // 1.234e-4 -> 1.234e-4 (Rust already writes no '+' and no padding)
        return s;
    }
    let digits = 3 - a.log10().floor() as i32;
    format!("{x:.*}", digits.max(0) as usize)
}

/// [`g`] of an optional value, `—` when absent.
pub(crate) fn go(x: Option<f64>) -> String {
    x.map(g).unwrap_or_else(|| "—".into())
}

/// Time to reach μa = 1 over a set of runs: "mean [min–max]" of those that
/// did, plus how many never did.
pub(crate) fn time_to_aggregate_cell(ts: &[Option<f64>]) -> String {
    let hit: Vec<f64> = ts.iter().flatten().copied().collect();
    let never = ts.len() - hit.len();
    if hit.is_empty() {
        return format!("never ({never}/{})", ts.len());
    }
    let lo = hit.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = hit.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut s = format!(
        "{} [{}–{}]",
        g(mean(hit.iter().copied()).unwrap_or(0.0)),
        g(lo),
        g(hi)
    );
    if never > 0 {
        let _ = write!(s, "; never in {never}/{}", ts.len());
    }
    s
}

/// Every study's test that its `Default` is what its flags default to.
#[cfg(test)]
pub(crate) fn assert_defaults_match_flags<A>()
where
    A: clap::Args + clap::FromArgMatches + Default + PartialEq + std::fmt::Debug,
{
    let m = A::augment_args(clap::Command::new("x"))
        .try_get_matches_from(["x"])
        .unwrap();
    assert_eq!(A::from_arg_matches(&m).unwrap(), A::default());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_format() {
        assert_eq!(g(0.41971), "0.4197");
        assert_eq!(g(169.4553), "169.5");
        assert_eq!(g(3.8e-4), "3.800e-4");
        assert_eq!(g(1.0), "1.000");
        assert_eq!(g(0.0), "0");
    }

    #[test]
    fn quoting() {
        assert_eq!(csv_text("a,b"), "\"a,b\"");
    }

    #[test]
    fn reserved_keys_refused() {
        let e = base_config(&["seed=3".into()]).unwrap_err();
        assert!(matches!(e, ExperimentError::Invalid(ref m) if m.contains("seed")));
        let e = base_config(&["nonsense=3".into()]).unwrap_err();
        assert!(matches!(e, ExperimentError::Invalid(ref m) if m.contains("nonsense")));
        assert_eq!(
            base_config(&["far_field_weight=0.5".into()])
                .unwrap()
                .far_field_weight,
            0.5
        );
    }
}
