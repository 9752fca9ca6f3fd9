//! `trajectories.gif`: a short looping animation of a run for documents.
//!
//! [`GIF_FRAMES`] frames, evenly spaced over the whole run
//! ([`crate::replay::frame_indices`]), [`GIF_DELAY_CS`] centiseconds each and
//! the last one held for [`GIF_HOLD_CS`], so a 100 s run plays in about 6 s.
//! The camera ([`crate::camera`]) turns 90° in azimuth over the clip at 25°
//! elevation and frames the swarm as it is at that moment (its centroid and
//! the largest distance from it plus dbar / 2, averaged over ±3 frames so
//! the zoom is smooth), with room around it: the packing is visible at
//! the end. Agents are discs
//! of diameter dbar in their colours (failed agents grey), with a trail of
//! the last 10 s. Each frame is drawn with plotters into an RGB buffer and
//! quantised to one global palette (NeuQuant), unchanged pixels left
//! transparent.

use crate::camera::{agent_color, Camera};
use crate::replay::{frame_indices, position_bounds, RunFiles};
use plotters::prelude::*;
use std::path::Path;

/// Animation size, pixels.
pub const GIF_SIZE: (u32, u32) = (480, 360);
/// Frames of the animation.
pub const GIF_FRAMES: usize = 60;
/// Delay of each frame, 1/100 s.
pub const GIF_DELAY_CS: u16 = 8;
/// Delay of the last frame, 1/100 s.
pub const GIF_HOLD_CS: u16 = 150;
/// The view's radius over the swarm's (room around it, and less
/// perspective than a tight fit).
const FRAME_MARGIN: f64 = 1.45;
/// Trail length, s.
const TRAIL_S: f64 = 10.0;
/// Trail points per agent.
const TRAIL_POINTS: usize = 12;

const BG: RGBColor = RGBColor(250, 250, 252);
const GRID: RGBColor = RGBColor(222, 224, 230);
const FAILED: RGBColor = RGBColor(150, 150, 150);

fn mix(a: [u8; 3], b: [u8; 3], t: f64) -> RGBColor {
    let m = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * t).round() as u8;
    RGBColor(m(a[0], b[0]), m(a[1], b[1]), m(a[2], b[2]))
}

/// Is agent `i` failed at step `k`?
fn failed_at(spans: &[crate::replay::FailedSpan], i: usize, k: u64) -> bool {
    spans
        .iter()
        .any(|s| s.agent == i && s.from <= k && s.until.is_none_or(|u| k < u))
}

/// Draw the animation of a run; returns the GIF's bytes. `out` names the
/// file in errors only.
pub fn render_gif(files: &RunFiles, out: &Path) -> Result<Vec<u8>, crate::ViewError> {
    let draw_err = |message: String| crate::ViewError::Draw {
        path: out.to_path_buf(),
        message,
    };
    swarm_plot::register_embedded_font().map_err(draw_err)?;
    let t = &files.trajectory;
    let n = t.n_agents;
    let k1 = t.recorded_states();
    let frames = frame_indices(k1, GIF_FRAMES);
    let spans = crate::replay::failed_spans(&files.summary);
    let pos = |k: usize, i: usize| -> [f64; 3] {
        let s = &t.states[k * n + i];
        [s[0], s[1], s[2]]
    };
    // Per-frame centroid and radius, then a ±3-frame moving average.
    let raw: Vec<([f64; 3], f64)> = frames
        .iter()
        .map(|&k| {
            let mut c = [0.0; 3];
            for i in 0..n {
                let p = pos(k, i);
                for d in 0..3 {
                    c[d] += p[d] / n as f64;
                }
            }
            let r = (0..n)
                .map(|i| {
                    let p = pos(k, i);
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt()
                })
                .fold(0.0, f64::max);
            (c, FRAME_MARGIN * (r + files.dbar / 2.0))
        })
        .collect();
    let smooth: Vec<([f64; 3], f64)> = (0..raw.len())
        .map(|j| {
            let lo = j.saturating_sub(3);
            let hi = (j + 3).min(raw.len() - 1);
            let m = (hi - lo + 1) as f64;
            let mut c = [0.0; 3];
            let mut r = 0.0;
            for (cj, rj) in &raw[lo..=hi] {
                for d in 0..3 {
                    c[d] += cj[d] / m;
                }
                r += rj / m;
            }
            (c, r)
        })
        .collect();
    // The floor: 1 m grid under the whole run's box.
    let (lo, hi) = position_bounds(t);
    let floor_z = lo[2] - files.dbar / 2.0;
    let (gx0, gx1) = ((lo[0] - 1.0).floor(), (hi[0] + 1.0).ceil());
    let (gy0, gy1) = ((lo[1] - 1.0).floor(), (hi[1] + 1.0).ceil());
    let trail_steps = (TRAIL_S / t.dt).round() as usize;
    let colors: Vec<[u8; 3]> = (0..n).map(agent_color).collect();

    let (w, h) = GIF_SIZE;
    let mut rendered: Vec<Vec<u8>> = Vec::with_capacity(frames.len());
    {
        for (j, &k) in frames.iter().enumerate() {
            let mut buf = vec![0u8; (w * h * 3) as usize];
            let tau = if frames.len() > 1 {
                j as f64 / (frames.len() - 1) as f64
            } else {
                0.0
            };
            let az = (-60.0f64 + 90.0 * tau).to_radians();
            let cam = Camera::fit(smooth[j].0, smooth[j].1, az, 25f64.to_radians());
            let pr = |p: [f64; 3]| cam.project(p, w as f64, h as f64);
            {
                let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                let de = |e: DrawingAreaErrorKind<_>| draw_err(e.to_string());
                root.fill(&BG).map_err(de)?;
                // floor grid
                let mut x = gx0;
                while x <= gx1 + 1e-9 {
                    if let (Some(a), Some(b)) = (pr([x, gy0, floor_z]), pr([x, gy1, floor_z])) {
                        root.draw(&PathElement::new(
                            vec![(a.x as i32, a.y as i32), (b.x as i32, b.y as i32)],
                            GRID,
                        ))
                        .map_err(de)?;
                    }
                    x += 1.0;
                }
                let mut y = gy0;
                while y <= gy1 + 1e-9 {
                    if let (Some(a), Some(b)) = (pr([gx0, y, floor_z]), pr([gx1, y, floor_z])) {
                        root.draw(&PathElement::new(
                            vec![(a.x as i32, a.y as i32), (b.x as i32, b.y as i32)],
                            GRID,
                        ))
                        .map_err(de)?;
                    }
                    y += 1.0;
                }
                // trails
                let k_from = k.saturating_sub(trail_steps);
                for (i, color) in colors.iter().enumerate() {
                    let pts: Vec<(i32, i32)> = (0..=TRAIL_POINTS)
                        .map(|m| k_from + (k - k_from) * m / TRAIL_POINTS)
                        .filter_map(|kk| pr(pos(kk, i)))
                        .map(|p| (p.x as i32, p.y as i32))
                        .collect();
                    if pts.len() > 1 {
                        root.draw(&PathElement::new(pts, mix(*color, [250, 250, 252], 0.55)))
                            .map_err(de)?;
                    }
                }
                // discs, far to near
                let mut discs: Vec<(usize, crate::camera::Projected)> = (0..n)
                    .filter_map(|i| pr(pos(k, i)).map(|p| (i, p)))
                    .collect();
                discs.sort_by(|a, b| b.1.depth.total_cmp(&a.1.depth));
                for (i, p) in discs {
                    let r = (p.px_per_m * files.dbar / 2.0).max(1.5);
                    let failed = failed_at(&spans, i, k as u64);
                    let base = if failed {
                        FAILED
                    } else {
                        RGBColor(colors[i][0], colors[i][1], colors[i][2])
                    };
                    let c = (p.x.round() as i32, p.y.round() as i32);
                    let rim = mix([base.0, base.1, base.2], [0, 0, 0], 0.35);
                    root.draw(&Circle::new(c, r.round() as i32, rim.filled()))
                        .map_err(de)?;
                    root.draw(&Circle::new(
                        c,
                        (r - 1.0).max(1.0).round() as i32,
                        base.filled(),
                    ))
                    .map_err(de)?;
                    if r >= 5.0 {
                        let hl = (c.0 - (0.3 * r) as i32, c.1 - (0.3 * r) as i32);
                        root.draw(&Circle::new(
                            hl,
                            (0.3 * r).round() as i32,
                            mix([base.0, base.1, base.2], [255, 255, 255], 0.45).filled(),
                        ))
                        .map_err(de)?;
                    }
                }
                // caption
                let row = files.metrics.iter().find(|r| r.step == k as u64);
                let mut cap = format!(
                    "{}  n = {}  t = {:.1} s",
                    crate::replay::strategy_name(&files.summary.strategy),
                    n,
                    k as f64 * t.dt
                );
                if let Some(r) = row {
                    cap.push_str(&format!("   μa = {:.2}  μp = {:.3}", r.mu_a, r.mu_p));
                }
                root.draw(&Text::new(
                    cap,
                    (10, 8),
                    (swarm_plot::FONT_FAMILY, 17.0)
                        .into_font()
                        .color(&BLACK.mix(0.8)),
                ))
                .map_err(de)?;
                root.present().map_err(de)?;
            }
            rendered.push(buf);
        }
    }
    encode(&rendered, w as u16, h as u16).map_err(|e| draw_err(e.to_string()))
}

/// One GIF of RGB frames: a global 255-colour palette (NeuQuant trained on
/// four frames spread over the clip), and in each frame after the first
/// the pixels equal to the previous frame's as the transparent index 255
/// (kept from before), which compresses to almost nothing.
fn encode(frames: &[Vec<u8>], w: u16, h: u16) -> Result<Vec<u8>, gif::EncodingError> {
    use std::collections::HashMap;
    const TRANSPARENT: u8 = 255;
    let last = frames.len().saturating_sub(1);
    let mut sample = Vec::new();
    for j in [0, last / 3, 2 * last / 3, last] {
        if let Some(f) = frames.get(j) {
            for px in f.chunks_exact(3) {
                sample.extend_from_slice(&[px[0], px[1], px[2], 255]);
            }
        }
    }
    let nq = color_quant::NeuQuant::new(10, 255, &sample);
    let mut palette = nq.color_map_rgb();
    palette.resize(256 * 3, 0);
    let mut cache: HashMap<[u8; 3], u8> = HashMap::new();
    let mut bytes = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut bytes, w, h, &palette)?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        let mut prev: Option<Vec<u8>> = None;
        for (j, f) in frames.iter().enumerate() {
            let idx: Vec<u8> = f
                .chunks_exact(3)
                .map(|px| {
                    let c = [px[0], px[1], px[2]];
                    *cache
                        .entry(c)
                        .or_insert_with(|| nq.index_of(&[c[0], c[1], c[2], 255]) as u8)
                })
                .collect();
            let mut out = idx.clone();
            if let Some(p) = &prev {
                for (o, (a, b)) in out.iter_mut().zip(idx.iter().zip(p)) {
                    if a == b {
                        *o = TRANSPARENT;
                    }
                }
            }
            let mut frame =
                gif::Frame::from_indexed_pixels(w, h, out, prev.is_some().then_some(TRANSPARENT));
            frame.delay = if j == last { GIF_HOLD_CS } else { GIF_DELAY_CS };
            frame.dispose = gif::DisposalMethod::Keep;
            enc.write_frame(&frame)?;
            prev = Some(idx);
        }
    }
    Ok(bytes)
}
