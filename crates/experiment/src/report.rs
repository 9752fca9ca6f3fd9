//! The parts every study's Markdown report shares: the settings lines
//! (overrides, note, compute), where and when it ran, the figures, and how
//! a study ends once its tables are written.

use crate::runner::ExecStats;
use crate::util::{self, g, go, nproc};
use crate::ExperimentError;
use std::fmt::Write as _;
use std::fs;
use std::path::Path;
use swarm_output::Summary;

/// The `- configuration overrides:` line and, when given, the `- note:` line.
pub(crate) fn push_overrides(md: &mut String, sets: &[String], note: Option<&str>) {
    let _ = writeln!(md, "- configuration overrides: {}", sets_line(sets));
    if let Some(n) = note {
        let _ = writeln!(md, "- note: {n}");
    }
}

/// The `- compute:` line: the runs' summed wall time, then what this
/// invocation computed. `parallel` (packing) names the worker count right
/// after the sum; `reused` is how the line calls the runs found finished.
pub(crate) fn push_compute(
    md: &mut String,
    all: &[Summary],
    stats: &ExecStats,
    parallel: Option<usize>,
    reused: &str,
) {
    let total_wall: f64 = all.iter().map(|s| s.wall_time_s).sum();
    let parallel = parallel
        .map(|w| format!(", {w} run(s) in parallel"))
        .unwrap_or_default();
    let _ = writeln!(
        md,
        "- compute: sum of the runs' wall times {} s{parallel}; this invocation computed {} run(s) \
         in {} s ({} {reused})",
        g(total_wall),
        stats.ran,
        g(stats.wall_s),
        stats.skipped
    );
}

/// The figure lines of a study run with `--no-figures`; `what` is
/// `figure` or `figures`.
pub(crate) fn not_drawn(what: &str) -> (Vec<String>, Option<String>) {
    (vec![format!("({what} not drawn: --no-figures)")], None)
}

/// The last step of every study: write the report `out/name`, then turn a
/// figure's failure (`fig_err`, reported after the tables are safe) into
/// the study's error; `which` is `the figure` or `a figure`.
pub(crate) fn finish(
    out: &Path,
    name: &str,
    md: &str,
    fig_err: Option<String>,
    which: &str,
) -> Result<(), ExperimentError> {
    util::write_atomic(&out.join(name), md)?;
    match fig_err {
        Some(e) => Err(ExperimentError::Failed(format!(
            "tables written, but {which} failed: {e}"
        ))),
        None => Ok(()),
    }
}

/// CPU model from /proc/cpuinfo.
fn cpu_model() -> String {
    fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// The command line of this process, shell-quoted.
fn command_line() -> String {
    std::env::args()
        .map(|a| shell_quote(&a))
        .collect::<Vec<_>>()
        .join(" ")
}

fn shell_quote(a: &str) -> String {
    let plain = !a.is_empty()
        && a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+@%".contains(c));
    if plain {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', "'\\''"))
    }
}

/// UTC date and time now, `YYYY-MM-DD HH:MM UTC`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02} UTC",
        rem / 3600,
        (rem % 3600) / 60
    )
}

/// The end every experiment's `README.md` shares: where and when it ran
/// and the command, then `files` (which files hold the values) and the
/// figures' lines under `## Figures`.
pub(crate) fn push_provenance(md: &mut String, files: &str, fig_lines: &[String]) {
    let _ = writeln!(md, "- machine: {}", machine_line());
    let _ = writeln!(md, "- written: {}", utc_now());
    let _ = writeln!(md, "- command: `{}`\n", command_line());
    md.push_str(files);
    md.push_str("\n\n## Figures\n\n");
    for l in fig_lines {
        md.push_str(l);
        md.push('\n');
    }
}

/// The machine, one line for the reports.
fn machine_line() -> String {
    format!("{} cores (nproc), CPU: {}", nproc(), cpu_model())
}

/// The `--set` overrides, for the reports.
pub(crate) fn sets_line(sets: &[String]) -> String {
    if sets.is_empty() {
        "none (paper Table I parameters, SPEC defaults)".into()
    } else {
        sets.iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The mu_p_opt of a set of summaries with its provenance, for the reports.
pub(crate) fn mu_p_opt_line(summaries: &[&Summary]) -> String {
    let mut seen: Vec<(usize, Option<f64>, String)> = Vec::new();
    for s in summaries {
        let key = (s.n_agents, s.mu_p_opt, s.mu_p_opt_source.clone());
        if !seen.contains(&key) {
            seen.push(key);
        }
    }
    seen.iter()
        .map(|(n, v, src)| format!("n = {n}: μp_opt = {} ({src})", go(*v)))
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting() {
        assert_eq!(shell_quote("--set"), "--set");
        assert_eq!(shell_quote("a b"), "'a b'");
    }

    #[test]
    fn date_is_plausible() {
        let d = utc_now();
        assert!(d.starts_with("20"), "{d}");
        assert!(d.ends_with("UTC"));
    }
}
