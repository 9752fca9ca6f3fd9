//! End-to-end tests of swarm-plot on synthetic run directories.
//!
//! Outputs are kept under `target/tmp/swarm-plot/<test>/` for inspection.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use swarm_output::{Summary, Trajectory, METRICS_HEADER};
use swarm_plot::{
    plot_metric_bands, plot_run, plot_solve_time_boxes, plot_trajectories, series_from_run,
    PlotError, Series,
};

fn out_dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("swarm-plot")
        .join(test);
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// Deterministic pseudo-random numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn summary(n: usize, seed: u64, strategy: &str, mu_p_opt: Option<f64>) -> Summary {
    Summary {
        n_agents: n,
        seed,
        strategy: strategy.into(),
        policy: "full".into(),
        solver: "enumerate".into(),
        clock: "lockstep".into(),
        steps: 1000,
        duration_s: 10.0,
        mu_a: 1.0,
        mu_p: 0.4,
        mu_p_opt,
        mu_p_opt_source: "table".into(),
        mu_delta: Some(0.1),
        mu_p_time_mean: 0.3,
        mu_delta_time_mean: Some(0.3),
        time_to_aggregate_s: Some(5.0),
        cost_j: 170.0,
        solve_time_mean_s: 4e-4,
        solve_time_p50_s: 3e-4,
        solve_time_p99_s: 1e-3,
        solve_time_max_s: 2e-3,
        solves: 20_000,
        min_distance_m: 0.5,
        nn_distance_median_m: Some(0.8),
        barycentre_drift_m: Some(0.01),
        collisions: 0,
        infeasible_solves: 0,
        deadline_misses: 0,
        deadline_misses_by_agent: Default::default(),
        critical_path_p99_s: None,
        critical_path_max_s: None,
        degraded_plans: 0,
        obstacle_collisions: None,
        min_obstacle_clearance_m: None,
        faults: vec![],
        rejected_messages: BTreeMap::new(),
        wall_time_s: 1.0,
        wall_time_per_step_s: 1e-3,
        config: serde_json::json!({"agents": n}),
    }
}

/// Synthetic metric rows: μa climbs in steps to 1, μp saturates at `p_end`.
fn write_metrics(dir: &Path, steps: usize, dt: f64, p_end: f64, wobble: f64) {
    let mut f = fs::File::create(dir.join("metrics.csv")).unwrap();
    writeln!(f, "{METRICS_HEADER}").unwrap();
    for k in 0..=steps {
        let t = k as f64 * dt;
        let tau = t / (steps as f64 * dt);
        let mu_a = (((0.25 + 1.2 * tau + wobble * (7.0 * tau).sin()) * 20.0).floor() / 20.0)
            .clamp(0.05, 1.0);
        let mu_p = p_end * (1.0 - (-4.0 * tau).exp()) * (1.0 + wobble * (11.0 * tau).sin()) + 0.02;
        let st = if k == 0 {
            String::new()
        } else {
            format!("{:e}", 3e-4 + 1e-5 * (k % 7) as f64)
        };
        writeln!(
            f,
            "{k},{t},{mu_a},{mu_p},{},{},{st},{st}",
            100.0 * (1.0 - tau),
            0.6 + 0.1 * tau
        )
        .unwrap();
    }
}

/// Agents start on a random grid in a 6 m cube and spiral towards the origin.
fn trajectory(n: usize, steps: usize, dt: f64, seed: u64) -> Trajectory {
    let mut rng = Lcg(seed);
    let starts: Vec<[f64; 3]> = (0..n)
        .map(|_| [0, 1, 2].map(|_| (rng.next() * 6.0).round() - 3.0 + 0.3 * rng.next()))
        .collect();
    let ends: Vec<[f64; 3]> = (0..n)
        .map(|_| [0, 1, 2].map(|_| (rng.next() - 0.5) * 1.2))
        .collect();
    let mut states = Vec::with_capacity((steps + 1) * n);
    for k in 0..=steps {
        let s = k as f64 / steps as f64;
        let w = 1.0 - (-5.0 * s).exp();
        for i in 0..n {
            let (a, b) = (starts[i], ends[i]);
            let swirl = 0.8 * (std::f64::consts::PI * s).sin();
            let x = a[0] + w * (b[0] - a[0]) + swirl * (a[1] - b[1]) * 0.2;
            let y = a[1] + w * (b[1] - a[1]) - swirl * (a[0] - b[0]) * 0.2;
            let z = a[2] + w * (b[2] - a[2]);
            states.push([x, y, z, 0.0, 0.0, 0.1 * s]);
        }
    }
    let modes = vec![0u8; steps * n];
    let mut solve_times = vec![3e-4f32; (steps + 1) * n];
    solve_times[steps * n..].fill(f32::NAN);
    Trajectory {
        n_agents: n,
        dt,
        states,
        modes,
        solve_times,
    }
}

fn write_run(dir: &Path, n: usize, seed: u64, strategy: &str) {
    fs::create_dir_all(dir).unwrap();
    write_metrics(dir, 1000, 0.01, 0.42, 0.02 * seed as f64);
    let s = summary(n, seed, strategy, Some(0.477));
    fs::write(
        dir.join("summary.json"),
        serde_json::to_string_pretty(&s).unwrap(),
    )
    .unwrap();
    let traj = trajectory(n, 1000, 0.01, seed);
    traj.write(&dir.join("trajectory.bin")).unwrap();
}

/// Width and height from the IHDR chunk, after checking the PNG signature.
fn png_size(path: &Path) -> (u32, u32) {
    let b = fs::read(path).unwrap();
    assert!(b.len() > 33, "{} is too short", path.display());
    assert_eq!(
        &b[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&b[12..16], b"IHDR");
    let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
    (w, h)
}

fn decode(path: &Path) -> image::RgbImage {
    image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8()
}

fn dark_pixels(img: &image::RgbImage, rows: std::ops::Range<u32>) -> usize {
    rows.flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&c| c < 110))
        .count()
}

fn check_pair(paths: &[PathBuf], size: (u32, u32)) {
    assert_eq!(paths.len(), 2, "{paths:?}");
    let (png, svg) = (&paths[0], &paths[1]);
    assert_eq!(png.extension().unwrap(), "png");
    assert_eq!(svg.extension().unwrap(), "svg");
    assert!(fs::metadata(png).unwrap().len() > 1000);
    assert_eq!(png_size(png), size);
    let img = decode(png);
    assert_eq!(img.dimensions(), size);
    let text = fs::read_to_string(svg).unwrap();
    assert!(text.contains("<svg"), "{}", svg.display());
    assert!(text.contains("<text"), "{} has no text", svg.display());
    assert!(text.contains(&format!("width=\"{}\"", size.0)));
}

#[test]
fn plot_run_writes_png_and_svg() {
    let dir = out_dir("plot_run").join("run");
    write_run(&dir, 20, 1, "dsmpc");
    let paths = plot_run(&dir).unwrap();
    assert_eq!(
        paths,
        [
            "metrics.png",
            "metrics.svg",
            "trajectories.png",
            "trajectories.svg"
        ]
        .map(|f| dir.join(f))
        .to_vec()
    );
    check_pair(&paths[..2], (1000, 860));
    check_pair(&paths[2..], (1500, 760));
    let svg = fs::read_to_string(&paths[1]).unwrap();
    assert!(svg.contains("μₚ* = 0.477"), "μp* line label missing");
    assert!(svg.contains("dSMPC, n = 20, seed 1"));
    // The trajectory figure has one line per agent in each view (plus the mesh).
    let svg = fs::read_to_string(&paths[3]).unwrap();
    assert!(svg.matches("<polyline").count() >= 40);
}

/// All or nothing: a run whose trajectory.bin is truncated gets no figure
/// at all (it once got metrics.png/.svg and then exit 1), and figures drawn
/// before stay as they were.
#[test]
fn a_truncated_trajectory_leaves_no_figure_written() {
    let dir = out_dir("plot_truncated").join("run");
    write_run(&dir, 6, 1, "dsmpc");
    let t = dir.join("trajectory.bin");
    let whole = fs::read(&t).unwrap();
    fs::write(&t, &whole[..whole.len() / 2]).unwrap();
    let e = plot_run(&dir).unwrap_err();
    assert!(
        matches!(&e, PlotError::Data { path, .. } if path == &t),
        "{e:?}"
    );
    assert!(!e.to_string().contains('{'), "a Debug struct in: {e}");
    let mut left: Vec<String> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.ends_with(".png") || f.ends_with(".svg"))
        .collect();
    left.sort();
    assert!(left.is_empty(), "figures written: {left:?}");
    // With the whole file back: all four, and nothing temporary left.
    fs::write(&t, &whole).unwrap();
    assert_eq!(plot_run(&dir).unwrap().len(), 4);
    assert!(fs::read_dir(&dir).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp")));
}

#[test]
fn plot_run_without_trajectory_or_summary() {
    let dir = out_dir("plot_run_partial").join("run.partial");
    fs::create_dir_all(&dir).unwrap();
    write_metrics(&dir, 50, 0.01, 0.3, 0.0);
    let paths = plot_run(&dir).unwrap();
    assert_eq!(
        paths,
        vec![dir.join("metrics.png"), dir.join("metrics.svg")]
    );
    assert_eq!(series_from_run(&dir).unwrap().label, "run.partial");
}

/// The embedded font really draws: the title band of a figure with a title
/// has many more dark pixels than the same figure with an empty title.
#[test]
fn title_glyphs_are_drawn() {
    let d = out_dir("title_glyphs");
    let s = Series {
        label: "x".into(),
        time_s: vec![0.0, 1.0],
        mu_a: vec![0.5, 1.0],
        mu_p: vec![0.1, 0.2],
    };
    let with = plot_metric_bands(
        std::slice::from_ref(&s),
        None,
        None,
        "Fig. 3 — μₐ, μₚ (dSMPC)",
        &d.join("with"),
    )
    .unwrap();
    let without =
        plot_metric_bands(std::slice::from_ref(&s), None, None, "", &d.join("without")).unwrap();
    let (a, b) = (decode(&with[0]), decode(&without[0]));
    let (na, nb) = (dark_pixels(&a, 0..30), dark_pixels(&b, 0..30));
    assert!(
        na > 300 && na > 10 * nb.max(1),
        "title band: {na} dark pixels with title, {nb} without"
    );
    // And the axes' tick labels are drawn too (the left label column is not empty).
    let left = (60..400).flat_map(|y| (0..70).map(move |x| (x, y)));
    let n = left
        .filter(|&(x, y)| a.get_pixel(x, y).0.iter().all(|&c| c < 110))
        .count();
    assert!(n > 100, "{n} dark pixels in the tick label column");
}

#[test]
fn metric_bands_with_faint_comparison() {
    let d = out_dir("bands");
    let mut main = Vec::new();
    let mut faint = Vec::new();
    for seed in 0..5 {
        let run = d.join(format!("csmpc-{seed}"));
        write_run(&run, 20, seed, "csmpc");
        main.push(series_from_run(&run).unwrap());
        let run = d.join(format!("dsmpc-{seed}"));
        fs::create_dir_all(&run).unwrap();
        write_metrics(
            &run,
            900 + 20 * seed as usize,
            0.01,
            0.38,
            0.03 * seed as f64,
        );
        fs::write(
            run.join("summary.json"),
            serde_json::to_string(&summary(20, seed, "dsmpc", Some(0.477))).unwrap(),
        )
        .unwrap();
        faint.push(series_from_run(&run).unwrap());
    }
    assert_eq!(main[0].label, "cSMPC");
    let paths = plot_metric_bands(
        &main,
        Some(&faint),
        Some(0.477),
        "Fig. 5 — cSMPC (dSMPC faint), n = 20",
        &d.join("fig5"),
    )
    .unwrap();
    check_pair(&paths, (1000, 860));
    let svg = fs::read_to_string(&paths[1]).unwrap();
    for s in [
        "cSMPC: mean of 5 runs",
        "cSMPC: median run",
        "dSMPC: mean of 5 runs",
        "μₐ* = 1",
    ] {
        assert!(svg.contains(s), "legend entry {s:?} missing");
    }
    // Runs of different lengths, NaNs and empty input.
    let mut odd = main.clone();
    odd[1].mu_p[10] = f64::NAN;
    odd[2].time_s.truncate(100);
    plot_metric_bands(&odd, None, None, "odd", &d.join("odd")).unwrap();
    assert!(matches!(
        plot_metric_bands(&[], None, None, "", &d.join("none")),
        Err(PlotError::Data { .. })
    ));
    let empty = Series {
        label: "e".into(),
        time_s: vec![],
        mu_a: vec![],
        mu_p: vec![],
    };
    assert!(matches!(
        plot_metric_bands(&[empty], None, None, "", &d.join("e")),
        Err(PlotError::Data { .. })
    ));
}

#[test]
fn missing_metrics_is_io_error_naming_the_path() {
    let dir = out_dir("missing").join("run");
    fs::create_dir_all(&dir).unwrap();
    let e = plot_run(&dir).unwrap_err();
    match &e {
        PlotError::Io { path, .. } => assert_eq!(path, &dir.join("metrics.csv")),
        other => panic!("expected Io, got {other:?}"),
    }
    assert!(
        e.to_string()
            .contains(&dir.join("metrics.csv").display().to_string()),
        "{e}"
    );
    assert!(matches!(series_from_run(&dir), Err(PlotError::Io { .. })));
}

#[test]
fn bad_input_files_are_data_errors() {
    let d = out_dir("bad");
    // Malformed metrics.csv.
    let dir = d.join("metrics");
    fs::create_dir_all(&dir).unwrap();
    fs::write(
        dir.join("metrics.csv"),
        format!("{METRICS_HEADER}\n0,0,x,1\n"),
    )
    .unwrap();
    let e = plot_run(&dir).unwrap_err();
    assert!(
        matches!(&e, PlotError::Data { path, .. } if path == &dir.join("metrics.csv")),
        "{e:?}"
    );
    // Header only.
    fs::write(dir.join("metrics.csv"), format!("{METRICS_HEADER}\n")).unwrap();
    assert!(matches!(plot_run(&dir), Err(PlotError::Data { .. })));
    // Corrupt summary.json and trajectory.bin.
    write_metrics(&dir, 10, 0.01, 0.3, 0.0);
    fs::write(dir.join("summary.json"), "{ not json").unwrap();
    let e = plot_run(&dir).unwrap_err();
    assert!(
        matches!(&e, PlotError::Data { path, .. } if path == &dir.join("summary.json")),
        "{e:?}"
    );
    fs::remove_file(dir.join("summary.json")).unwrap();
    fs::write(dir.join("trajectory.bin"), [1u8, 2, 3]).unwrap();
    let e = plot_run(&dir).unwrap_err();
    assert!(
        matches!(&e, PlotError::Data { path, .. } if path == &dir.join("trajectory.bin")),
        "{e:?}"
    );
    assert!(e.to_string().contains("trajectory.bin"), "{e}");
    // Inconsistent in-memory trajectory.
    let mut t = trajectory(3, 10, 0.01, 1);
    t.states.pop();
    assert!(matches!(
        plot_trajectories(&t, &d.join("t"), ""),
        Err(PlotError::Data { .. })
    ));
    let t = Trajectory::default();
    assert!(matches!(
        plot_trajectories(&t, &d.join("t"), ""),
        Err(PlotError::Data { .. })
    ));
    // Unwritable output.
    fs::write(d.join("file"), "x").unwrap();
    let s = Series {
        label: "x".into(),
        time_s: vec![0.0],
        mu_a: vec![1.0],
        mu_p: vec![0.1],
    };
    let e = plot_metric_bands(&[s], None, None, "", &d.join("file").join("fig")).unwrap_err();
    assert!(matches!(e, PlotError::Io { .. }), "{e:?}");
}

#[test]
fn large_trajectory_is_downsampled() {
    let d = out_dir("large");
    let t = trajectory(150, 10_000, 0.01, 7);
    let paths = plot_trajectories(&t, &d.join("fig4"), "Fig. 4 — n = 150").unwrap();
    check_pair(&paths, (1500, 760));
    let svg = fs::metadata(&paths[1]).unwrap().len();
    assert!(svg < 8_000_000, "SVG is {svg} bytes");
}

#[test]
fn solve_time_boxes_three_groups() {
    let d = out_dir("boxes");
    let mut rng = Lcg(42);
    // Log-normal-ish solve times spanning > 2 decades, with a few slow outliers.
    let groups: Vec<(usize, Vec<f64>)> = [10usize, 50, 150]
        .iter()
        .map(|&n| {
            let scale = 3e-4 * (n as f64 / 10.0).powf(0.3);
            let v = (0..5000)
                .map(|i| {
                    let g = (0..4).map(|_| rng.next()).sum::<f64>() - 2.0;
                    let x = scale * (1.2 * g).exp();
                    if i % 500 == 0 {
                        x * 40.0
                    } else {
                        x
                    }
                })
                .collect();
            (n, v)
        })
        .collect();
    let paths =
        plot_solve_time_boxes(&groups, &d.join("fig7"), "Fig. 7 — dSMPC solve times").unwrap();
    check_pair(&paths, (1000, 650));
    let svg = fs::read_to_string(&paths[1]).unwrap();
    assert!(svg.contains("10⁻"), "log axis labels expected");
    for n in ["10", "50", "150"] {
        assert!(
            svg.contains(&format!(">{n}</text>")) || svg.contains(&format!(">\n{n}\n</text>")),
            "label n = {n}"
        );
    }
    // Narrow range: linear axis; an empty group and NaNs are tolerated.
    let lin = vec![
        (10, vec![1e-3, 1.2e-3, f64::NAN, 1.1e-3]),
        (20, vec![]),
        (30, vec![2e-3, 2.5e-3]),
    ];
    let paths = plot_solve_time_boxes(&lin, &d.join("linear"), "linear").unwrap();
    check_pair(&paths, (1000, 650));
    assert!(matches!(
        plot_solve_time_boxes(&[], &d.join("none"), ""),
        Err(PlotError::Data { .. })
    ));
    assert!(matches!(
        plot_solve_time_boxes(&[(5, vec![f64::NAN])], &d.join("nan"), ""),
        Err(PlotError::Data { .. })
    ));
}
