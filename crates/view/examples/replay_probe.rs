//! Measure a replay page in headless Chromium: its size and its time to
//! first frame, and optionally take a screenshot.
//!
//! ```sh
//! cargo run --release -p swarm-view --example replay_probe -- DIR/replay.html \
//!     [--loads 7] [--size 1200x900] [--hash 't=40&follow=1'] [--screenshot out.png]
//! ```
//!
//! Time to first frame is the page's own `performance.now()` (milliseconds
//! since the navigation started) two animation frames after its first
//! drawing of the scene, i.e. once that frame has been painted: it covers
//! reading and parsing the file, decoding the data and drawing. Each load
//! is a new page in one browser; the first load (a fresh browser) is
//! printed apart from the median of the others. Each load is followed by
//! one of a baseline page (an empty canvas, the same two-animation-frame
//! clock), so the browser's own cost of opening any page is measured in the
//! same invocation: the difference of the medians is the replay's.

use std::path::PathBuf;
use std::time::Duration;
use swarm_view::browser::{Browser, LaunchOptions};

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut page: Option<PathBuf> = None;
    let mut loads = 7usize;
    let mut size = (1200u32, 900u32);
    let mut hash = String::new();
    let mut shot: Option<PathBuf> = None;
    while let Some(a) = args.next() {
        let mut val = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--loads" => loads = val()?.parse()?,
            "--size" => {
                let v = val()?;
                let (w, h) = v.split_once('x').ok_or("--size WxH")?;
                size = (w.parse()?, h.parse()?);
            }
            "--hash" => hash = val()?,
            "--screenshot" => shot = Some(PathBuf::from(val()?)),
            _ if page.is_none() => page = Some(PathBuf::from(&a)),
            _ => return Err(format!("unexpected argument {a}").into()),
        }
    }
    let page = page.ok_or(
        "usage: replay_probe PAGE.html [--loads N] [--size WxH] [--hash H] [--screenshot PNG]",
    )?;
    let bytes = std::fs::metadata(&page)?.len();
    let mut url = format!("file://{}", page.canonicalize()?.display());
    if !hash.is_empty() {
        url = format!("{url}#{hash}");
    }
    let base_page =
        std::env::temp_dir().join(format!("replay-probe-baseline-{}.html", std::process::id()));
    std::fs::write(
        &base_page,
        "<!DOCTYPE html><meta charset=\"utf-8\"><canvas></canvas><script>\
         const t0 = performance.now(); requestAnimationFrame(() => requestAnimationFrame(() => {\
         window.replayState = { firstDrawMs: t0, firstFrameMs: performance.now() }; }));</script>",
    )?;
    let base_url = format!("file://{}", base_page.display());
    let mut b = Browser::launch(&LaunchOptions::default())?;
    let mut times: Vec<(f64, f64)> = Vec::new();
    let mut base: Vec<f64> = Vec::new();
    for k in 0..loads.max(1) {
        let p = b.new_page(size.0, size.1)?;
        b.navigate(&p, &url)?;
        b.wait_for(
            &p,
            "window.replayState && window.replayState.firstFrameMs",
            Duration::from_secs(60),
        )?;
        let s = b.eval(&p, "window.replayState")?;
        let draw = s["firstDrawMs"].as_f64().unwrap_or(f64::NAN);
        let frame = s["firstFrameMs"].as_f64().unwrap_or(f64::NAN);
        if k == 0 {
            println!(
                "{}: {} bytes, n = {}, {} frames, {} run(s)",
                page.display(),
                bytes,
                s["n"],
                s["frames"],
                s["runs"]
            );
        }
        println!(
            "load {}: first frame drawn {draw:.0} ms, painted {frame:.0} ms",
            k + 1
        );
        times.push((draw, frame));
        if k + 1 == loads.max(1) {
            if let Some(out) = &shot {
                std::fs::write(out, b.screenshot(&p)?)?;
                println!("screenshot: {}", out.display());
            }
        }
        b.close_page(p)?;
        let q = b.new_page(size.0, size.1)?;
        b.navigate(&q, &base_url)?;
        let v = b.wait_for(
            &q,
            "window.replayState && window.replayState.firstFrameMs",
            Duration::from_secs(60),
        )?;
        base.push(v.as_f64().unwrap_or(f64::NAN));
        b.close_page(q)?;
    }
    let _ = std::fs::remove_file(&base_page);
    let mut rest: Vec<f64> = times.iter().skip(1).map(|t| t.1).collect();
    rest.sort_by(f64::total_cmp);
    if !rest.is_empty() {
        println!(
            "time to first frame: {:.0} ms (first load, fresh browser); median of the other {} loads {:.0} ms (min {:.0}, max {:.0})",
            times[0].1,
            rest.len(),
            rest[rest.len() / 2],
            rest[0],
            rest[rest.len() - 1]
        );
        let mut bs: Vec<f64> = base.iter().skip(1).copied().collect();
        bs.sort_by(f64::total_cmp);
        println!(
            "baseline (an empty canvas page, same loads): median {:.0} ms; the replay's own share {:.0} ms",
            bs[bs.len() / 2],
            rest[rest.len() / 2] - bs[bs.len() / 2]
        );
    }
    b.close()?;
    Ok(())
}
