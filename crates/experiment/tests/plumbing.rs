//! The studies' plumbing with tiny settings: files, resume, interruption,
//! refusal of bad flags.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::SystemTime;
use swarm_experiment::ablation::{self, AblationArgs};
use swarm_experiment::runner::RunSettings;
use swarm_experiment::scaling::{self, ScalingArgs};
use swarm_experiment::table2::{self, Table2Args};
use swarm_experiment::{Control, ExperimentError, MEASURED_COLUMNS};

fn tiny(out: &Path) -> Table2Args {
    Table2Args {
        out: out.to_path_buf(),
        seeds: 2,
        duration: 1.0,
        strategies: "dsmpc,dclf".into(),
        agents: 6,
        runs: two_workers(),
        ..Default::default()
    }
}

fn two_workers() -> RunSettings {
    RunSettings {
        jobs: Some(2),
        ..Default::default()
    }
}

fn quiet(stop: &AtomicBool) -> Control<'_> {
    Control {
        stop,
        progress: false,
        on_step: None,
    }
}

fn non_empty(p: &Path) {
    let m = fs::metadata(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    assert!(m.len() > 0, "{} is empty", p.display());
}

/// The CSV as rows of column → value.
fn csv_rows(p: &Path) -> Vec<BTreeMap<String, String>> {
    let text = fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            // No quoted commas in the columns compared here except mu_p_opt_source,
            // which is the same for every row: split naively but keep the tail.
            let mut cells = Vec::new();
            let mut cur = String::new();
            let mut q = false;
            for c in l.chars() {
                match c {
                    '"' => q = !q,
                    ',' if !q => cells.push(std::mem::take(&mut cur)),
                    c => cur.push(c),
                }
            }
            cells.push(cur);
            assert_eq!(cells.len(), header.len(), "{l}");
            header.iter().cloned().zip(cells).collect()
        })
        .collect()
}

fn without_measured(rows: &[BTreeMap<String, String>]) -> Vec<BTreeMap<String, String>> {
    rows.iter()
        .map(|r| {
            r.iter()
                .filter(|(k, _)| !MEASURED_COLUMNS.contains(&k.as_str()))
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        })
        .collect()
}

fn mtime(p: &Path) -> SystemTime {
    fs::metadata(p).unwrap().modified().unwrap()
}

fn list(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn table2_files_resume_and_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t2");
    let args = tiny(&out);
    let stop = AtomicBool::new(false);
    table2::run(&args, &quiet(&stop)).unwrap();

    for f in ["table2_runs.csv", "table2.md"] {
        non_empty(&out.join(f));
    }
    for stem in ["fig3_dsmpc", "fig4_trajectories", "fig6_dclf"] {
        non_empty(&out.join(format!("{stem}.png")));
        non_empty(&out.join(format!("{stem}.svg")));
    }
    // cSMPC did not run: no Fig. 5.
    assert!(!out.join("fig5_csmpc.png").exists());

    let rows = csv_rows(&out.join("table2_runs.csv"));
    let keys: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r["strategy"].clone(), r["seed"].clone()))
        .collect();
    let want: Vec<(String, String)> =
        [("dsmpc", "1"), ("dsmpc", "2"), ("dclf", "1"), ("dclf", "2")]
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
    assert_eq!(keys, want);
    assert!(rows
        .iter()
        .all(|r| r["n_agents"] == "6" && r["steps"] == "100"));

    let md = fs::read_to_string(out.join("table2.md")).unwrap();
    for s in [
        "dSMPC",
        "dCLF",
        "0.4197",
        "169.5",
        "μp_opt",
        "command:",
        "machine:",
        "written:",
        "`\n\nPer-run values: `table2_runs.csv`; run directories: `runs/`.\n\n## Figures\n\n",
    ] {
        assert!(md.contains(s), "table2.md lacks {s:?}:\n{md}");
    }
    assert!(!md.contains("cSMPC |"), "cSMPC row without cSMPC runs");
    assert_eq!(
        list(&out.join("runs")),
        ["dclf-seed1", "dclf-seed2", "dsmpc-seed1", "dsmpc-seed2"]
    );

    // Resume: delete one run directory; only it is recomputed.
    let runs = out.join("runs");
    let keep = ["dsmpc-seed1", "dclf-seed1", "dclf-seed2"];
    let before: Vec<SystemTime> = keep
        .iter()
        .map(|r| mtime(&runs.join(r).join("summary.json")))
        .collect();
    fs::remove_dir_all(runs.join("dsmpc-seed2")).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(20));
    table2::run(&args, &quiet(&stop)).unwrap();
    let after: Vec<SystemTime> = keep
        .iter()
        .map(|r| mtime(&runs.join(r).join("summary.json")))
        .collect();
    assert_eq!(before, after, "a finished run was recomputed");
    assert!(runs.join("dsmpc-seed2/summary.json").is_file());
    let rows2 = csv_rows(&out.join("table2_runs.csv"));
    assert_eq!(without_measured(&rows), without_measured(&rows2));
    // The reused runs' rows are identical in every column.
    assert_eq!(rows[0], rows2[0]);
    assert_eq!(rows[2..], rows2[2..]);

    // A finished run of another configuration is refused, nothing is touched.
    let mut other = args.clone();
    other.runs.set = vec!["far_field_weight=0.5".into()];
    let e = table2::run(&other, &quiet(&stop)).unwrap_err();
    assert!(
        matches!(e, ExperimentError::Invalid(ref m) if m.contains("different configuration")),
        "{e}"
    );

    // A finished run written before a key existed reads back with that key's
    // current default; it is refused, not reused as if it had flown that default.
    let cfg_path = runs.join("dclf-seed1/config.toml");
    let text = fs::read_to_string(&cfg_path).unwrap();
    let old: String = text
        .lines()
        .filter(|l| !l.starts_with("far_field_norm"))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_ne!(old, text, "config.toml has no far_field_norm line");
    fs::write(&cfg_path, old).unwrap();
    let e = table2::run(&args, &quiet(&stop)).unwrap_err();
    assert!(
        matches!(e, ExperimentError::Invalid(ref m) if m.contains("older version") && m.contains("far_field_norm")),
        "{e}"
    );
}

#[test]
fn interrupted_run_leaves_nothing_half_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("t2");
    let mut args = tiny(&out);
    args.seeds = 1;
    args.strategies = "dsmpc".into();
    args.runs.jobs = Some(1);
    args.no_figures = true;
    let stop = AtomicBool::new(false);
    let seen = AtomicU64::new(0);
    let hook = |_: &str, done: u64, _: u64| {
        seen.fetch_max(done, Ordering::SeqCst);
        if done >= 10 {
            stop.store(true, Ordering::SeqCst);
        }
    };
    let ctl = Control {
        stop: &stop,
        progress: false,
        on_step: Some(&hook),
    };
    let e = table2::run(&args, &ctl).unwrap_err();
    assert!(
        matches!(e, ExperimentError::Failed(ref m) if m.contains("interrupted")),
        "{e}"
    );
    assert!(seen.load(Ordering::SeqCst) < 100);
    // Nothing half-written: no run directory, no .partial, no tables.
    let runs = out.join("runs");
    assert!(list(&runs).is_empty(), "left behind: {:?}", list(&runs));
    assert!(!out.join("table2_runs.csv").exists());

    let stop2 = AtomicBool::new(false);
    table2::run(&args, &quiet(&stop2)).unwrap();
    assert_eq!(list(&runs), ["dsmpc-seed1"]);
    assert!(runs.join("dsmpc-seed1/summary.json").is_file());
    non_empty(&out.join("table2.md"));
}

fn assert_invalid_writes_nothing(r: Result<(), ExperimentError>, out: &Path, needle: &str) {
    match r {
        Err(ExperimentError::Invalid(m)) => {
            assert!(m.contains(needle), "message {m:?} does not name {needle:?}")
        }
        other => panic!("expected Invalid naming {needle:?}, got {other:?}"),
    }
    assert!(!out.exists(), "{} was written", out.display());
}

#[test]
fn invalid_flags_are_refused_before_writing() {
    let tmp = tempfile::tempdir().unwrap();
    let out: PathBuf = tmp.path().join("never");
    let stop = AtomicBool::new(false);
    let c = quiet(&stop);
    let t = |f: &dyn Fn(&mut Table2Args)| {
        let mut a = tiny(&out);
        f(&mut a);
        table2::run(&a, &c)
    };
    assert_invalid_writes_nothing(t(&|a| a.strategies = "dsmpc,foo".into()), &out, "foo");
    assert_invalid_writes_nothing(t(&|a| a.seeds = 0), &out, "--seeds 0");
    assert_invalid_writes_nothing(t(&|a| a.duration = -1.0), &out, "-1");
    assert_invalid_writes_nothing(t(&|a| a.runs.jobs = Some(0)), &out, "--jobs 0");
    assert_invalid_writes_nothing(t(&|a| a.agents = 1), &out, "agents");
    assert_invalid_writes_nothing(
        t(&|a| a.runs.set = vec!["horizon=banana".into()]),
        &out,
        "banana",
    );
    assert_invalid_writes_nothing(t(&|a| a.runs.set = vec!["nokey=1".into()]), &out, "nokey");
    assert_invalid_writes_nothing(
        t(&|a| a.strategy_seeds = vec!["csmpc=2".into()]),
        &out,
        "csmpc",
    );

    let s = ScalingArgs {
        out: out.clone(),
        sizes: "10,x".into(),
        ..Default::default()
    };
    assert_invalid_writes_nothing(scaling::run(&s, &c), &out, "\"x\"");
    let s = ScalingArgs {
        out: out.clone(),
        processes: true,
        sizes: "1".into(),
        ..Default::default()
    };
    assert_invalid_writes_nothing(scaling::run(&s, &c), &out, "--sizes 1");
    let a = AblationArgs {
        out: out.clone(),
        variants: "nope".into(),
        ..Default::default()
    };
    assert_invalid_writes_nothing(ablation::run(&a, &c), &out, "nope");

    // An --out that is a file.
    let file = tmp.path().join("a-file");
    fs::write(&file, "x").unwrap();
    let mut a = tiny(&file);
    a.seeds = 1;
    let r = table2::run(&a, &c);
    assert!(
        matches!(r, Err(ExperimentError::Invalid(ref m)) if m.contains("a-file")),
        "{r:?}"
    );
    assert_eq!(fs::read_to_string(&file).unwrap(), "x");
}

#[test]
fn scaling_and_ablation_tiny() {
    let tmp = tempfile::tempdir().unwrap();
    let stop = AtomicBool::new(false);
    let out = tmp.path().join("sc");
    let s = ScalingArgs {
        out: out.clone(),
        sizes: "4,8".into(),
        seeds: 2,
        duration: 0.5,
        runs: two_workers(),
        ..Default::default()
    };
    scaling::run(&s, &quiet(&stop)).unwrap();
    for f in [
        "scaling.csv",
        "scaling.md",
        "scaling_runs.csv",
        "fig7_solve_times.png",
        "fig7_solve_times.svg",
    ] {
        non_empty(&out.join(f));
    }
    let rows = csv_rows(&out.join("scaling.csv"));
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["n"], "4");
    assert_eq!(rows[1]["n"], "8");
    // 2 runs x 50 steps x 8 agents solves.
    assert_eq!(rows[1]["solves"], "800");
    let md = fs::read_to_string(out.join("scaling.md")).unwrap();
    assert!(md.contains("n = 8 / at n = 4"), "{md}");
    assert!(md.contains("reduced settings"));

    let out = tmp.path().join("ab");
    let a = AblationArgs {
        out: out.clone(),
        agents: 5,
        seeds: 1,
        duration: 0.3,
        variants: "baseline,far-field-none,order-inside-out".into(),
        runs: two_workers(),
        ..Default::default()
    };
    ablation::run(&a, &quiet(&stop)).unwrap();
    for f in [
        "ablation.csv",
        "ablation.md",
        "ablation_runs.csv",
        "ablation_baseline.png",
    ] {
        non_empty(&out.join(f));
    }
    let rows = csv_rows(&out.join("ablation.csv"));
    let names: Vec<&str> = rows.iter().map(|r| r["variant"].as_str()).collect();
    assert_eq!(names, ["baseline", "far-field-none", "order-inside-out"]);
    let cfg = fs::read_to_string(out.join("runs/far-field-none-seed1/config.toml")).unwrap();
    assert!(cfg.contains("far_field = \"none\""), "{cfg}");
    let cfg = fs::read_to_string(out.join("runs/order-inside-out-seed1/config.toml")).unwrap();
    assert!(cfg.contains("solve_order = \"inside-out\""), "{cfg}");
}
