//! The reference table `mu_p_opt(n)`: published best-known densities plus
//! values computed by [`crate::pack`], with provenance, and its CSV format
//! (`n,radius,density,provenance,source`).

use crate::{pack, pack_from, PackOptions, Packing};
use std::fmt;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Where a reference value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Provenance {
    /// Taken from the literature (`data/ssp_density.csv`).
    Published,
    /// Computed by this crate's optimiser (a certified packing exists).
    Computed,
}

impl Provenance {
    /// The CSV spelling: `published` or `computed`.
    pub fn as_str(self) -> &'static str {
        match self {
            Provenance::Published => "published",
            Provenance::Computed => "computed",
        }
    }
}

/// One row of the reference table.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRow {
    /// Number of spheres.
    pub n: usize,
    /// Common radius in a unit container, if known.
    pub radius: Option<f64>,
    /// Density `n r^3` (for published rows: as published).
    pub density: f64,
    /// Published or computed.
    pub provenance: Provenance,
    /// Free-text source / provenance detail.
    pub source: String,
}

/// Errors of the reference-table CSV readers.
#[derive(Debug, Clone, PartialEq)]
pub enum ReferenceError {
    /// The text has no header line.
    Empty,
    /// The header is not the expected one.
    BadHeader { expected: String, found: String },
    /// A line (1-based) has the wrong number of fields.
    FieldCount {
        line: usize,
        expected: usize,
        found: usize,
    },
    /// A quoted field is not closed on its line.
    UnterminatedQuote { line: usize },
    /// A field does not hold a valid value (`column` named, text quoted).
    BadValue {
        line: usize,
        column: &'static str,
        value: String,
    },
    /// The same `n` appears twice (second occurrence at `line`).
    DuplicateN { line: usize, n: usize },
}

impl fmt::Display for ReferenceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReferenceError::Empty => write!(f, "CSV text is empty (no header)"),
            ReferenceError::BadHeader { expected, found } => {
                write!(f, "bad CSV header {found:?}, expected {expected:?}")
            }
            ReferenceError::FieldCount {
                line,
                expected,
                found,
            } => write!(f, "line {line}: {found} fields, expected {expected}"),
            ReferenceError::UnterminatedQuote { line } => {
                write!(f, "line {line}: unterminated quoted field")
            }
            ReferenceError::BadValue {
                line,
                column,
                value,
            } => write!(f, "line {line}: invalid {column} value {value:?}"),
            ReferenceError::DuplicateN { line, n } => {
                write!(f, "line {line}: n = {n} appears more than once")
            }
        }
    }
}

impl std::error::Error for ReferenceError {}

/// Splits one CSV line (RFC 4180 quoting, `""` escapes a quote; no line
/// breaks inside fields).
fn split_csv_line(line: &str, lineno: usize) -> Result<Vec<String>, ReferenceError> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut in_quotes = false;
    let mut at_field_start = true;
    while let Some(c) = chars.next() {
        if in_quotes {
            if c == '"' {
                if chars.peek() == Some(&'"') {
                    cur.push('"');
                    chars.next();
                } else {
                    in_quotes = false;
                }
            } else {
                cur.push(c);
            }
        } else if c == '"' && at_field_start {
            in_quotes = true;
            at_field_start = false;
        } else if c == ',' {
            fields.push(std::mem::take(&mut cur));
            at_field_start = true;
        } else {
            cur.push(c);
            at_field_start = false;
        }
    }
    if in_quotes {
        return Err(ReferenceError::UnterminatedQuote { line: lineno });
    }
    fields.push(cur);
    Ok(fields)
}

fn quote(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

fn bad(line: usize, column: &'static str, value: &str) -> ReferenceError {
    ReferenceError::BadValue {
        line,
        column,
        value: value.to_string(),
    }
}

fn parse_n(s: &str, line: usize) -> Result<usize, ReferenceError> {
    match s.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(bad(line, "n", s)),
    }
}

fn parse_unit(s: &str, line: usize, column: &'static str) -> Result<f64, ReferenceError> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(bad(line, column, s)),
    }
}

fn parse_radius(s: &str, line: usize) -> Result<Option<f64>, ReferenceError> {
    if s.trim().is_empty() {
        Ok(None)
    } else {
        parse_unit(s, line, "radius").map(Some)
    }
}

/// Iterates over non-empty data lines with 1-based line numbers, after
/// checking the header.
fn data_lines<'a>(
    text: &'a str,
    header: &str,
) -> Result<impl Iterator<Item = (usize, &'a str)>, ReferenceError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')));
    let (_, first) = lines
        .by_ref()
        .find(|(_, l)| !l.trim().is_empty())
        .ok_or(ReferenceError::Empty)?;
    let first = first.trim().trim_start_matches('\u{feff}');
    if first != header {
        return Err(ReferenceError::BadHeader {
            expected: header.to_string(),
            found: first.to_string(),
        });
    }
    Ok(lines.filter(|(_, l)| !l.trim().is_empty()))
}

fn check_unique(rows: &[ReferenceRow], line: usize) -> Result<(), ReferenceError> {
    if let Some(last) = rows.last() {
        if rows[..rows.len() - 1].iter().any(|r| r.n == last.n) {
            return Err(ReferenceError::DuplicateN { line, n: last.n });
        }
    }
    Ok(())
}

/// Parses the shared published table (`n,radius,density,source`; the radius
/// may be empty; sources are quoted and may contain commas). Rows are
/// returned in file order, all with [`Provenance::Published`].
pub fn load_published(csv_text: &str) -> Result<Vec<ReferenceRow>, ReferenceError> {
    let mut rows = Vec::new();
    for (line, l) in data_lines(csv_text, "n,radius,density,source")? {
        let f = split_csv_line(l, line)?;
        if f.len() != 4 {
            return Err(ReferenceError::FieldCount {
                line,
                expected: 4,
                found: f.len(),
            });
        }
        rows.push(ReferenceRow {
            n: parse_n(&f[0], line)?,
            radius: parse_radius(&f[1], line)?,
            density: parse_unit(&f[2], line, "density")?,
            provenance: Provenance::Published,
            source: f[3].clone(),
        });
        check_unique(&rows, line)?;
    }
    Ok(rows)
}

/// Header of the reference table.
pub const REFERENCE_HEADER: &str = "n,radius,density,provenance,source";

/// Writes rows as CSV with header `n,radius,density,provenance,source`.
/// Numbers use Rust's shortest round-trip formatting (so parsing gives back
/// the same `f64`); the source is always quoted.
pub fn write_reference_csv(rows: &[ReferenceRow]) -> String {
    let mut out = String::from(REFERENCE_HEADER);
    out.push('\n');
    for r in rows {
        let radius = r.radius.map(|v| format!("{v}")).unwrap_or_default();
        out.push_str(&format!(
            "{},{},{},{},{}\n",
            r.n,
            radius,
            r.density,
            r.provenance.as_str(),
            quote(&r.source)
        ));
    }
    out
}

/// Parses a table written by [`write_reference_csv`].
pub fn parse_reference_csv(text: &str) -> Result<Vec<ReferenceRow>, ReferenceError> {
    let mut rows = Vec::new();
    for (line, l) in data_lines(text, REFERENCE_HEADER)? {
        let f = split_csv_line(l, line)?;
        if f.len() != 5 {
            return Err(ReferenceError::FieldCount {
                line,
                expected: 5,
                found: f.len(),
            });
        }
        let provenance = match f[3].trim() {
            "published" => Provenance::Published,
            "computed" => Provenance::Computed,
            other => return Err(bad(line, "provenance", other)),
        };
        rows.push(ReferenceRow {
            n: parse_n(&f[0], line)?,
            radius: parse_radius(&f[1], line)?,
            density: parse_unit(&f[2], line, "density")?,
            provenance,
            source: f[4].clone(),
        });
        check_unique(&rows, line)?;
    }
    Ok(rows)
}

/// How many starts the table builder gives `n` spheres: `base` for
/// `n <= full_until`, then `base · full_until / n` (rounded up), at least `min`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StartSchedule {
    pub base: usize,
    pub full_until: usize,
    pub min: usize,
}

impl StartSchedule {
    /// The same number of starts for every `n`.
    pub fn constant(starts: usize) -> Self {
        StartSchedule {
            base: starts,
            full_until: usize::MAX,
            min: starts,
        }
    }

    /// Starts for `n` spheres (at least 1).
    pub fn starts(&self, n: usize) -> usize {
        let s = if n <= self.full_until {
            self.base
        } else {
            (self.base * self.full_until).div_ceil(n).max(self.min)
        };
        s.max(1)
    }
}

/// Options of [`build_reference_with`].
#[derive(Debug, Clone, PartialEq)]
pub struct BuildOptions {
    /// Optimiser options; `pack.starts` is replaced per `n` by `schedule`.
    pub pack: PackOptions,
    /// Starts per `n`.
    pub schedule: StartSchedule,
    /// Worker threads (at least 1).
    pub threads: usize,
}

/// A computed entry: the packing and how it was obtained.
struct Computed {
    packing: Packing,
    starts: usize,
    from_next: bool,
}

fn computed_source(c: &Computed, opts: &PackOptions) -> String {
    let mut s = format!(
        "computed by swarm-packing ssp-reference (starts={}, hops={}, seed={})",
        c.starts, opts.hops, opts.seed
    );
    if c.from_next {
        s.push_str("; improved from the n+1 packing minus one sphere");
    }
    s
}

/// Builds the table for `n = 1..=n_max`: published rows take precedence,
/// every other `n` is computed with [`pack`] using `opts` as given (single
/// thread). See [`build_reference_with`].
pub fn build_reference(
    published: &[ReferenceRow],
    n_max: usize,
    opts: &PackOptions,
) -> Vec<ReferenceRow> {
    let b = BuildOptions {
        pack: opts.clone(),
        schedule: StartSchedule::constant(opts.starts),
        threads: 1,
    };
    build_reference_with(published, n_max, &b, &|_| {})
}

/// Builds the table for `n = 1..=n_max` on `opts.threads` threads, calling
/// `progress` with a one-line message after each computed `n`.
///
/// Published rows (those with `n <= n_max`) are copied. Every other `n` is
/// packed with `opts.schedule.starts(n)` starts. Then, for `n` from high to
/// low, if the computed `n+1` packing has a larger radius than the computed
/// `n` packing, the `n+1` packing minus one sphere is re-optimised with
/// [`pack_from`] and replaces the `n` packing (noted in the source), since
/// `r_opt(n) >= r_opt(n+1)`. An `n` whose optimisation fails is left out.
pub fn build_reference_with(
    published: &[ReferenceRow],
    n_max: usize,
    opts: &BuildOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> Vec<ReferenceRow> {
    let is_published = |n: usize| published.iter().any(|r| r.n == n);
    // Largest first for load balance.
    let todo: Vec<usize> = (1..=n_max).rev().filter(|&n| !is_published(n)).collect();
    let results: Mutex<Vec<Option<Computed>>> = Mutex::new((0..=n_max).map(|_| None).collect());
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let t0 = Instant::now();
    std::thread::scope(|sc| {
        for _ in 0..opts.threads.max(1) {
            sc.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&n) = todo.get(k) else { break };
                let starts = opts.schedule.starts(n);
                let po = PackOptions {
                    starts,
                    ..opts.pack.clone()
                };
                let t = Instant::now();
                let res = pack(n, &po);
                let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                let msg = match &res {
                    Ok(p) => format!(
                        "[{d}/{}] n={n} starts={starts} r={:.9} density={:.6} ({:.1}s, total {:.0}s)",
                        todo.len(),
                        p.radius,
                        p.density(),
                        t.elapsed().as_secs_f64(),
                        t0.elapsed().as_secs_f64()
                    ),
                    Err(e) => format!("[{d}/{}] n={n} FAILED: {e}", todo.len()),
                };
                progress(&msg);
                if let Ok(packing) = res {
                    if let Ok(mut g) = results.lock() {
                        g[n] = Some(Computed {
                            packing,
                            starts,
                            from_next: false,
                        });
                    }
                }
            });
        }
    });
    let mut computed = match results.into_inner() {
        Ok(v) => v,
        Err(p) => p.into_inner(),
    };
    // Monotonicity repair: r_opt(n) >= r_opt(n+1).
    for n in (2..n_max).rev() {
        let (Some(a), Some(b)) = (&computed[n], &computed[n + 1]) else {
            continue;
        };
        if b.packing.radius <= a.packing.radius {
            continue;
        }
        let init = &b.packing.centres[..n];
        if let Ok(p) = pack_from(init, &opts.pack) {
            if p.radius > a.packing.radius && p.verify().is_ok() {
                progress(&format!(
                    "repair n={n}: r {:.9} -> {:.9} from n+1 packing",
                    a.packing.radius, p.radius
                ));
                let starts = a.starts;
                computed[n] = Some(Computed {
                    packing: p,
                    starts,
                    from_next: true,
                });
            }
        }
    }
    let mut rows = Vec::new();
    for (n, comp) in computed.iter().enumerate().skip(1) {
        if let Some(r) = published.iter().find(|r| r.n == n) {
            rows.push(r.clone());
        } else if let Some(c) = comp {
            rows.push(ReferenceRow {
                n,
                radius: Some(c.packing.radius),
                density: c.packing.density(),
                provenance: Provenance::Computed,
                source: computed_source(c, &opts.pack),
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_handles_quotes_and_commas() {
        let f = split_csv_line(r#"1,,0.5,"a, ""b"", c""#, 1).unwrap();
        assert_eq!(f, vec!["1", "", "0.5", r#"a, "b", c"#]);
        assert_eq!(
            split_csv_line(r#"1,"open"#, 7),
            Err(ReferenceError::UnterminatedQuote { line: 7 })
        );
    }

    #[test]
    fn schedule() {
        let s = StartSchedule {
            base: 40,
            full_until: 20,
            min: 3,
        };
        assert_eq!(s.starts(10), 40);
        assert_eq!(s.starts(40), 20);
        assert_eq!(s.starts(1000), 3);
        assert_eq!(StartSchedule::constant(0).starts(5), 1);
    }

    #[test]
    fn build_small_table() {
        let published = load_published(
            "n,radius,density,source\n1,1,1,\"x\"\n3,0.464101615138,0.299889,\"y, z\"\n",
        )
        .unwrap();
        let o = PackOptions {
            starts: 2,
            hops: 1,
            ..PackOptions::default()
        };
        let rows = build_reference(&published, 5, &o);
        assert_eq!(
            rows.iter().map(|r| r.n).collect::<Vec<_>>(),
            vec![1, 2, 3, 4, 5]
        );
        assert_eq!(rows[2], published[1]);
        assert_eq!(rows[1].provenance, Provenance::Computed);
        assert!(rows[1].source.contains("starts=2, hops=1, seed=0"));
        let back = parse_reference_csv(&write_reference_csv(&rows)).unwrap();
        assert_eq!(back, rows);
    }
}
