//! Builds the sphere-in-sphere reference table `mu_p_opt(n)`, n = 1..=n_max.
//!
//! ```text
//! ssp-reference --published PATH --n-max N --starts K --seed S --out PATH
//!               [--hops H] [--full-until F] [--min-starts M] [--threads T]
//! ```
//!
//! Published rows are copied from `--published`; every other `n` is packed
//! with `K` starts for `n <= F` and `ceil(K F / n)` (at least `M`) beyond,
//! each start followed by `H` basin-hopping steps. Progress goes to stderr.
//! Exit status: 0 on success, 2 on bad arguments or a bad published file,
//! 1 if the output cannot be written.

use std::process::ExitCode;
use std::time::Instant;
use swarm_packing::{
    build_reference_with, load_published, write_reference_csv, BuildOptions, PackOptions,
    Provenance, StartSchedule,
};

const USAGE: &str =
    "usage: ssp-reference --published PATH --n-max N --starts K --seed S --out PATH \
[--hops H] [--full-until F] [--min-starts M] [--threads T]";

struct Args {
    published: String,
    out: String,
    n_max: usize,
    seed: u64,
    schedule: StartSchedule,
    hops: usize,
    threads: usize,
}

fn parse_num<T: std::str::FromStr>(flag: &str, v: &str) -> Result<T, String> {
    v.parse::<T>()
        .map_err(|_| format!("{flag}: invalid value {v:?} (expected a non-negative integer)"))
}

fn parse_args(argv: &[String]) -> Result<Args, String> {
    let mut published = None;
    let mut out = None;
    let mut n_max = None;
    let mut starts = None;
    let mut seed = None;
    let mut hops = PackOptions::default().hops;
    let mut full_until = 40usize;
    let mut min_starts = 8usize;
    let mut threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        if flag == "-h" || flag == "--help" {
            return Err(USAGE.to_string());
        }
        let Some(v) = it.next() else {
            return Err(format!("{flag}: missing value\n{USAGE}"));
        };
        match flag.as_str() {
            "--published" => published = Some(v.clone()),
            "--out" => out = Some(v.clone()),
            "--n-max" => n_max = Some(parse_num::<usize>(flag, v)?),
            "--starts" => starts = Some(parse_num::<usize>(flag, v)?),
            "--seed" => seed = Some(parse_num::<u64>(flag, v)?),
            "--hops" => hops = parse_num(flag, v)?,
            "--full-until" => full_until = parse_num(flag, v)?,
            "--min-starts" => min_starts = parse_num(flag, v)?,
            "--threads" => threads = parse_num(flag, v)?,
            other => return Err(format!("unknown argument {other:?}\n{USAGE}")),
        }
    }
    let need = |name: &str| format!("missing required argument {name}\n{USAGE}");
    let n_max = n_max.ok_or_else(|| need("--n-max"))?;
    if n_max == 0 {
        return Err("--n-max: invalid value \"0\" (must be at least 1)".to_string());
    }
    let starts = starts.ok_or_else(|| need("--starts"))?;
    if starts == 0 {
        return Err("--starts: invalid value \"0\" (must be at least 1)".to_string());
    }
    if threads == 0 {
        return Err("--threads: invalid value \"0\" (must be at least 1)".to_string());
    }
    Ok(Args {
        published: published.ok_or_else(|| need("--published"))?,
        out: out.ok_or_else(|| need("--out"))?,
        n_max,
        seed: seed.ok_or_else(|| need("--seed"))?,
        schedule: StartSchedule {
            base: starts,
            full_until,
            min: min_starts.min(starts),
        },
        hops,
        threads,
    })
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let args = match parse_args(&argv) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("ssp-reference: {e}");
            return ExitCode::from(2);
        }
    };
    let text = match std::fs::read_to_string(&args.published) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("ssp-reference: --published {:?}: {e}", args.published);
            return ExitCode::from(2);
        }
    };
    let published = match load_published(&text) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("ssp-reference: --published {:?}: {e}", args.published);
            return ExitCode::from(2);
        }
    };
    let opts = BuildOptions {
        pack: PackOptions {
            seed: args.seed,
            hops: args.hops,
            ..PackOptions::default()
        },
        schedule: args.schedule,
        threads: args.threads,
    };
    eprintln!(
        "ssp-reference: n = 1..={}, {} published, schedule {:?}, hops {}, seed {}, {} threads",
        args.n_max,
        published.iter().filter(|r| r.n <= args.n_max).count(),
        args.schedule,
        args.hops,
        args.seed,
        args.threads
    );
    let t0 = Instant::now();
    let rows = build_reference_with(&published, args.n_max, &opts, &|m| eprintln!("{m}"));
    let missing: Vec<usize> = (1..=args.n_max)
        .filter(|n| !rows.iter().any(|r| r.n == *n))
        .collect();
    if !missing.is_empty() {
        eprintln!("ssp-reference: warning: no value for n = {missing:?}");
    }
    // r_opt(n-1) >= r_opt(n): flag computed rows below the next published radius.
    for w in rows.windows(2) {
        if let (Provenance::Computed, Provenance::Published, Some(a), Some(b)) =
            (w[0].provenance, w[1].provenance, w[0].radius, w[1].radius)
        {
            if a < b {
                eprintln!(
                    "ssp-reference: note: computed r({}) = {a:.9} < published r({}) = {b:.9}",
                    w[0].n, w[1].n
                );
            }
        }
    }
    if let Err(e) = std::fs::write(&args.out, write_reference_csv(&rows)) {
        eprintln!("ssp-reference: --out {:?}: {e}", args.out);
        return ExitCode::from(1);
    }
    eprintln!(
        "ssp-reference: wrote {} rows to {} in {:.1}s",
        rows.len(),
        args.out,
        t0.elapsed().as_secs_f64()
    );
    ExitCode::SUCCESS
}
