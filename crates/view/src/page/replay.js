'use strict';
// swarm replay page. Data: the JSON in #replay-data (format swarm-replay/1,
// written by the swarm-view crate; see its docs for the decimation and the
// quantisation). The camera is the one of crates/view/src/camera.rs.
(function () {
  const DATA = JSON.parse(document.getElementById('replay-data').textContent);
  const $ = (id) => document.getElementById(id);
  const scene = $('scene'), curves = $('curves'), slider = $('slider'), playBtn = $('play');
  const sctx = scene.getContext('2d'), cctx = curves.getContext('2d');
  const FOV = 40 * Math.PI / 180;
  const AZ0 = -60 * Math.PI / 180, EL0 = 25 * Math.PI / 180;
  const TRAIL_S = 10;
  const FOLLOW_MARGIN = 1.2; // room around the swarm when following it
  const S = {
    runIndex: -1, frame: 0, playing: false, simT: 0, speed: 10, trails: true, follow: false,
    az: AZ0, el: EL0, zoom: 1, violations: [], firstFrameMs: null, firstDrawMs: null,
    drawn: 0, discs: [], draws: 0, dpr: 1,
  };
  let R = null; // the decoded current run
  let curveImage = null;

  document.addEventListener('securitypolicyviolation', (e) => {
    S.violations.push(e.violatedDirective + ' ' + e.blockedURI);
    publish();
  });

  // ---- data ---------------------------------------------------------------
  function decode(meta) {
    const n = meta.n, F = meta.frame_step.length;
    const bin = atob(meta.pos);
    if (bin.length !== F * n * 6) throw new Error('position data of ' + meta.name + ' has the wrong length');
    const pos = new Float32Array(F * n * 3);
    const lo = meta.lo, sc = meta.scale;
    for (let j = 0, b = 0; j < pos.length; j++, b += 2) {
      const q = bin.charCodeAt(b) | (bin.charCodeAt(b + 1) << 8);
      pos[j] = lo[j % 3] + q * sc[j % 3];
    }
    const times = meta.frame_step.map((k) => k * meta.dt);
    const hi = [0, 1, 2].map((d) => lo[d] + 65535 * sc[d]);
    const center = [0, 1, 2].map((d) => (lo[d] + hi[d]) / 2);
    // The smallest sphere about the box's centre holding every position.
    let r2 = 0;
    for (let j = 0; j < pos.length; j += 3) {
      r2 = Math.max(r2, (pos[j] - center[0]) ** 2 + (pos[j + 1] - center[1]) ** 2 + (pos[j + 2] - center[2]) ** 2);
    }
    const radius = Math.sqrt(r2) + meta.dbar / 2;
    const rgb = [];
    for (let i = 0; i < n; i++) rgb.push(hsl((i * 137.508) % 360, 0.62, 0.5));
    const failed = new Map();
    for (const s of meta.failed) {
      if (!failed.has(s.agent)) failed.set(s.agent, []);
      failed.get(s.agent).push(s);
    }
    const trailFrames = F > 1 ? Math.max(1, Math.round(TRAIL_S / (times[F - 1] / (F - 1) || 1))) : 0;
    return { meta, n, F, pos, times, lo, hi, center, radius, rgb, failed, trailFrames };
  }

  // CSS Color 4 hsl() -> [r, g, b] bytes (same formula as camera::hsl_to_rgb).
  function hsl(h, s, l) {
    const f = (n) => {
      const k = (n + h / 30) % 12;
      const a = s * Math.min(l, 1 - l);
      const v = l - a * Math.max(-1, Math.min(k - 3, 9 - k, 1));
      return Math.max(0, Math.min(255, Math.round(v * 255)));
    };
    return [f(0), f(8), f(4)];
  }
  const css = (c, a) => a === undefined ? 'rgb(' + c.join(',') + ')' : 'rgba(' + c.join(',') + ',' + a + ')';
  const mix = (c, d, t) => c.map((x, k) => Math.round(x + (d[k] - x) * t));

  function isFailed(i, step) {
    const spans = R.failed.get(i);
    if (!spans) return false;
    return spans.some((s) => s.from <= step && (s.until === null || step < s.until));
  }

  function agentPos(j, i) {
    const o = (j * R.n + i) * 3;
    return [R.pos[o], R.pos[o + 1], R.pos[o + 2]];
  }

  // ---- camera -------------------------------------------------------------
  function camera(W, H) {
    let target = R.center, radius = R.radius;
    if (S.follow) {
      const c = [0, 0, 0];
      for (let i = 0; i < R.n; i++) {
        const p = agentPos(S.frame, i);
        for (let d = 0; d < 3; d++) c[d] += p[d] / R.n;
      }
      let r = 0;
      for (let i = 0; i < R.n; i++) {
        const p = agentPos(S.frame, i);
        r = Math.max(r, Math.hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]));
      }
      target = c; radius = FOLLOW_MARGIN * (r + R.meta.dbar / 2);
    }
    const dist = radius / Math.sin(FOV / 2) * S.zoom;
    const el = Math.max(-89, Math.min(89, S.el * 180 / Math.PI)) * Math.PI / 180;
    const back = [Math.cos(el) * Math.cos(S.az), Math.cos(el) * Math.sin(S.az), Math.sin(el)];
    const eye = [0, 1, 2].map((k) => target[k] + dist * back[k]);
    const f = back.map((x) => -x);
    const rl = Math.hypot(f[0], f[1]);
    const r = [f[1] / rl, -f[0] / rl, 0];
    const u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
    const focal = (Math.min(W, H) / 2) / Math.tan(FOV / 2);
    return {
      project(p) {
        const d0 = p[0] - eye[0], d1 = p[1] - eye[1], d2 = p[2] - eye[2];
        const z = d0 * f[0] + d1 * f[1] + d2 * f[2];
        if (z <= 0.01 * dist) return null;
        return {
          x: W / 2 + focal * (d0 * r[0] + d1 * r[1] + d2 * r[2]) / z,
          y: H / 2 - focal * (d0 * u[0] + d1 * u[1] + d2 * u[2]) / z,
          depth: z, k: focal / z,
        };
      },
    };
  }

  // ---- drawing ------------------------------------------------------------
  function resize() {
    S.dpr = window.devicePixelRatio || 1;
    for (const c of [scene, curves]) {
      c.width = Math.max(1, Math.round(c.clientWidth * S.dpr));
      c.height = Math.max(1, Math.round(c.clientHeight * S.dpr));
    }
    curveImage = null;
  }

  function line(ctx, a, b) {
    if (!a || !b) return;
    ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y);
  }

  function drawScene() {
    const W = scene.clientWidth, H = scene.clientHeight;
    const ctx = sctx;
    ctx.setTransform(S.dpr, 0, 0, S.dpr, 0, 0);
    ctx.fillStyle = '#fafafc';
    ctx.fillRect(0, 0, W, H);
    const cam = camera(W, H);
    const m = R.meta, dbar = m.dbar;
    // floor grid (1 m) under the run's box, and the axes at its corner
    const fz = R.lo[2] - dbar / 2;
    const x0 = Math.floor(R.lo[0] - 1), x1 = Math.ceil(R.hi[0] + 1);
    const y0 = Math.floor(R.lo[1] - 1), y1 = Math.ceil(R.hi[1] + 1);
    ctx.lineWidth = 1; ctx.strokeStyle = '#dfe1e7';
    ctx.beginPath();
    for (let x = x0; x <= x1; x++) line(ctx, cam.project([x, y0, fz]), cam.project([x, y1, fz]));
    for (let y = y0; y <= y1; y++) line(ctx, cam.project([x0, y, fz]), cam.project([x1, y, fz]));
    ctx.stroke();
    const o = [x0, y0, fz];
    const axes = [[[1, 0, 0], '#c0392b', 'x'], [[0, 1, 0], '#27ae60', 'y'], [[0, 0, 1], '#2c6fbb', 'z']];
    ctx.font = '12px system-ui, sans-serif';
    for (const [d, col, name] of axes) {
      const a = cam.project(o), b = cam.project([o[0] + d[0], o[1] + d[1], o[2] + d[2]]);
      if (!a || !b) continue;
      ctx.strokeStyle = col; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y); ctx.stroke();
      ctx.fillStyle = col; ctx.fillText(name, b.x + 3, b.y - 3);
    }
    // trails
    const j = S.frame, step = m.frame_step[j];
    if (S.trails && R.trailFrames > 0 && j > 0) {
      const j0 = Math.max(0, j - R.trailFrames);
      ctx.lineWidth = 2;
      for (let i = 0; i < R.n; i++) {
        ctx.strokeStyle = css(R.rgb[i], 0.6);
        ctx.beginPath();
        let pen = false;
        for (let jj = j0; jj <= j; jj++) {
          const p = cam.project(agentPos(jj, i));
          if (!p) { pen = false; continue; }
          if (pen) ctx.lineTo(p.x, p.y); else { ctx.moveTo(p.x, p.y); pen = true; }
        }
        ctx.stroke();
      }
    }
    // agents: spheres of diameter dbar, far to near
    const discs = [];
    for (let i = 0; i < R.n; i++) {
      const p = cam.project(agentPos(j, i));
      if (p) discs.push({ i, x: p.x, y: p.y, r: Math.max(1.5, p.k * dbar / 2), depth: p.depth });
    }
    discs.sort((a, b) => b.depth - a.depth);
    let drawn = 0;
    for (const d of discs) {
      const failed = isFailed(d.i, step);
      const base = failed ? [150, 150, 150] : R.rgb[d.i];
      const g = ctx.createRadialGradient(d.x - 0.35 * d.r, d.y - 0.35 * d.r, 0.05 * d.r, d.x, d.y, d.r);
      g.addColorStop(0, css(mix(base, [255, 255, 255], 0.6)));
      g.addColorStop(0.5, css(base));
      g.addColorStop(1, css(mix(base, [0, 0, 0], 0.4)));
      ctx.fillStyle = g;
      ctx.beginPath(); ctx.arc(d.x, d.y, d.r, 0, 2 * Math.PI); ctx.fill();
      if (failed) {
        ctx.strokeStyle = '#444'; ctx.lineWidth = 1.5; ctx.setLineDash([3, 3]);
        ctx.stroke(); ctx.setLineDash([]);
      }
      d.failed = failed;
      d.rgb = base;
      if (d.x + d.r >= 0 && d.x - d.r <= W && d.y + d.r >= 0 && d.y - d.r <= H) drawn++;
    }
    S.discs = discs;
    S.drawn = drawn;
  }

  function niceStep(span, target) {
    const raw = span / target, p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }

  function curveGeom() {
    const W = curves.clientWidth, H = curves.clientHeight;
    const m = R.meta;
    const T = Math.max(m.steps * m.dt, 1e-9);
    let ymax = 1.05;
    for (const v of m.curve_mu_p) ymax = Math.max(ymax, v * 1.05);
    const L = 44, Rr = 12, Tp = 10, B = 24;
    return {
      W, H, T, ymax, L, Rr, Tp, B,
      X: (t) => L + (W - L - Rr) * t / T,
      Y: (v) => Tp + (H - Tp - B) * (1 - v / ymax),
      tOf: (x) => Math.max(0, Math.min(T, (x - L) / (W - L - Rr) * T)),
    };
  }

  function drawCurves() {
    const g = curveGeom();
    const ctx = cctx, m = R.meta;
    ctx.setTransform(S.dpr, 0, 0, S.dpr, 0, 0);
    if (!curveImage) {
      ctx.fillStyle = '#fff'; ctx.fillRect(0, 0, g.W, g.H);
      ctx.font = '11px system-ui, sans-serif'; ctx.fillStyle = '#555'; ctx.strokeStyle = '#e6e8ee'; ctx.lineWidth = 1;
      ctx.beginPath();
      for (let v = 0; v <= g.ymax + 1e-9; v += 0.25) {
        ctx.moveTo(g.L, g.Y(v)); ctx.lineTo(g.W - g.Rr, g.Y(v));
        ctx.fillText(v.toFixed(2), 6, g.Y(v) + 4);
      }
      const ts = niceStep(g.T, 8);
      for (let t = 0; t <= g.T + 1e-9; t += ts) {
        ctx.moveTo(g.X(t), g.Tp); ctx.lineTo(g.X(t), g.H - g.B);
        ctx.fillText(String(+t.toFixed(3)), g.X(t) - 8, g.H - 8);
      }
      ctx.stroke();
      ctx.fillText('t (s)', 6, g.H - 6);
      if (m.mu_p_opt !== null) {
        ctx.strokeStyle = '#009628'; ctx.setLineDash([5, 4]); ctx.lineWidth = 1.2;
        ctx.beginPath(); ctx.moveTo(g.L, g.Y(m.mu_p_opt)); ctx.lineTo(g.W - g.Rr, g.Y(m.mu_p_opt)); ctx.stroke();
        ctx.setLineDash([]);
      }
      for (const [vals, col] of [[m.curve_mu_a, '#0046dc'], [m.curve_mu_p, '#d7191c']]) {
        ctx.strokeStyle = col; ctx.lineWidth = 1.6; ctx.beginPath();
        for (let k = 0; k < vals.length; k++) {
          const x = g.X(m.curve_t[k]), y = g.Y(vals[k]);
          if (k === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
        }
        ctx.stroke();
      }
      let lx = g.L + 8;
      for (const [name, col] of [['μa', '#0046dc'], ['μp', '#d7191c']].concat(m.mu_p_opt !== null ? [['μp*', '#009628']] : [])) {
        ctx.fillStyle = col; ctx.fillRect(lx, g.Tp + 4, 14, 3);
        ctx.fillStyle = '#333'; ctx.fillText(name, lx + 18, g.Tp + 9); lx += 52;
      }
      curveImage = ctx.getImageData(0, 0, curves.width, curves.height);
    } else {
      ctx.putImageData(curveImage, 0, 0);
    }
    const t = R.times[S.frame];
    ctx.strokeStyle = '#222'; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(g.X(t), g.Tp); ctx.lineTo(g.X(t), g.H - g.B); ctx.stroke();
    for (const [v, col] of [[m.mu_a[S.frame], '#0046dc'], [m.mu_p[S.frame], '#d7191c']]) {
      if (v === null) continue;
      ctx.fillStyle = col; ctx.beginPath(); ctx.arc(g.X(t), g.Y(v), 3.5, 0, 2 * Math.PI); ctx.fill();
    }
  }

  function fmt(v, d) { return v === null || v === undefined ? '–' : v.toFixed(d); }

  function readout() {
    const m = R.meta, j = S.frame;
    const T = m.steps * m.dt;
    $('time').textContent = 't = ' + R.times[j].toFixed(2) + ' s / ' + T.toFixed(2) + ' s';
    let nf = 0;
    for (const d of S.discs) if (d.failed) nf++;
    let html = '<span class="a">μa = ' + fmt(m.mu_a[j], 3) + '</span> · <span class="p">μp = ' + fmt(m.mu_p[j], 4) + '</span>';
    if (m.mu_p_opt !== null) html += ' (μp* = ' + m.mu_p_opt.toFixed(4) + ')';
    html += ' · frame ' + (j + 1) + ' / ' + R.F + ', step ' + m.frame_step[j];
    if (nf > 0) html += ' · <span class="f">' + nf + ' failed (grey)</span>';
    $('readout').innerHTML = html;
    slider.value = String(j);
  }

  function publish() {
    if (!R) return;
    const j = S.frame;
    const st = {
      ready: true, format: DATA.format, run: R.meta.name, runIndex: S.runIndex, runs: DATA.runs.length,
      n: R.n, frame: j, frames: R.F, step: R.meta.frame_step[j], t: R.times[j],
      muA: R.meta.mu_a[j], muP: R.meta.mu_p[j], drawn: S.drawn, playing: S.playing, draws: S.draws,
      trails: S.trails, follow: S.follow,
      failed: S.discs.filter((d) => d.failed).length, violations: S.violations.slice(),
      firstDrawMs: S.firstDrawMs, firstFrameMs: S.firstFrameMs,
    };
    $('replay-state').textContent = JSON.stringify(st);
    st.discs = S.discs.map((d) => ({ i: d.i, x: d.x, y: d.y, r: d.r, rgb: d.rgb, failed: d.failed }));
    window.replayState = st;
  }

  function draw() {
    if (!R) return;
    drawScene();
    drawCurves();
    readout();
    S.draws++;
    if (S.firstDrawMs === null) {
      S.firstDrawMs = performance.now();
      // Two animation frames later the first frame has been painted.
      requestAnimationFrame(() => requestAnimationFrame(() => {
        S.firstFrameMs = performance.now();
        publish();
      }));
    }
    publish();
  }

  // ---- runs ---------------------------------------------------------------
  function loadRun(k) {
    const meta = DATA.runs[k];
    R = decode(meta);
    S.runIndex = k;
    S.frame = 0; S.simT = 0;
    slider.max = String(R.F - 1);
    slider.value = '0';
    curveImage = null;
    const T = meta.steps * meta.dt;
    const h = meta.headline;
    let info = meta.strategy + ' · n = ' + meta.n + ' · seed ' + meta.seed + ' · dbar = ' + meta.dbar + ' m · ' +
      T.toFixed(1) + ' s (' + meta.steps + ' steps) · ' + R.F + ' frames' +
      (R.F > 1 ? ' (every ' + (T / (R.F - 1)).toFixed(2) + ' s)' : '') +
      ' · end: μa ' + h.mu_a.toFixed(3) + ', μp ' + h.mu_p.toFixed(4) +
      ', min distance ' + h.min_distance_m.toFixed(3) + ' m, ' + h.collisions + ' collisions';
    if (h.time_to_aggregate_s !== null) info += ', aggregated at ' + h.time_to_aggregate_s.toFixed(1) + ' s';
    $('runinfo').textContent = info;
    $('run').value = String(k);
  }

  function setFrame(j) {
    S.frame = Math.max(0, Math.min(R.F - 1, j | 0));
    S.simT = R.times[S.frame];
    draw();
  }

  // ---- playback -----------------------------------------------------------
  let lastTs = null;
  function tick(ts) {
    if (!S.playing) return;
    if (lastTs !== null) {
      S.simT += (ts - lastTs) / 1000 * S.speed;
      let j = S.frame;
      while (j + 1 < R.F && R.times[j + 1] <= S.simT) j++;
      S.frame = j;
      if (j + 1 >= R.F) setPlaying(false);
    }
    lastTs = ts;
    draw();
    if (S.playing) requestAnimationFrame(tick);
  }
  function setPlaying(on) {
    if (on && S.frame + 1 >= R.F) { S.frame = 0; S.simT = 0; }
    S.playing = on;
    playBtn.textContent = on ? '❚❚ Pause' : '▶ Play';
    lastTs = null;
    if (on) requestAnimationFrame(tick); else publish();
  }

  // ---- input --------------------------------------------------------------
  slider.addEventListener('input', () => setFrame(+slider.value));
  playBtn.addEventListener('click', () => setPlaying(!S.playing));
  $('speed').addEventListener('change', (e) => { S.speed = +e.target.value; });
  $('trails').addEventListener('change', (e) => { S.trails = e.target.checked; draw(); });
  $('follow').addEventListener('change', (e) => { S.follow = e.target.checked; draw(); });
  $('run').addEventListener('change', (e) => { setPlaying(false); loadRun(+e.target.value); draw(); });
  let drag = null;
  scene.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY, az: S.az, el: S.el };
    scene.setPointerCapture(e.pointerId);
    scene.classList.add('dragging');
  });
  scene.addEventListener('pointermove', (e) => {
    if (drag) {
      S.az = drag.az - (e.clientX - drag.x) * 0.01;
      S.el = Math.max(-1.55, Math.min(1.55, drag.el + (e.clientY - drag.y) * 0.01));
      draw();
      return;
    }
    const rect = scene.getBoundingClientRect();
    const x = e.clientX - rect.left, y = e.clientY - rect.top;
    const tip = $('hover');
    for (let k = S.discs.length - 1; k >= 0; k--) {
      const d = S.discs[k];
      if ((x - d.x) ** 2 + (y - d.y) ** 2 <= d.r * d.r) {
        const p = agentPos(S.frame, d.i);
        tip.textContent = 'agent ' + d.i + (d.failed ? ' (failed)' : '') + ' · (' + p.map((v) => v.toFixed(2)).join(', ') + ') m';
        tip.style.left = (x + 12) + 'px'; tip.style.top = (y + 8) + 'px'; tip.style.display = 'block';
        return;
      }
    }
    tip.style.display = 'none';
  });
  const endDrag = () => { drag = null; scene.classList.remove('dragging'); };
  scene.addEventListener('pointerup', endDrag);
  scene.addEventListener('pointercancel', endDrag);
  scene.addEventListener('pointerleave', () => { $('hover').style.display = 'none'; });
  scene.addEventListener('wheel', (e) => {
    e.preventDefault();
    S.zoom = Math.max(0.15, Math.min(6, S.zoom * Math.exp(e.deltaY * 0.001)));
    draw();
  }, { passive: false });
  scene.addEventListener('dblclick', () => { S.az = AZ0; S.el = EL0; S.zoom = 1; draw(); });
  let seeking = false;
  const seek = (e) => {
    const g = curveGeom(), rect = curves.getBoundingClientRect();
    const t = g.tOf(e.clientX - rect.left);
    let best = 0;
    for (let j = 0; j < R.F; j++) if (Math.abs(R.times[j] - t) < Math.abs(R.times[best] - t)) best = j;
    setFrame(best);
  };
  curves.addEventListener('pointerdown', (e) => { seeking = true; curves.setPointerCapture(e.pointerId); seek(e); });
  curves.addEventListener('pointermove', (e) => { if (seeking) seek(e); });
  curves.addEventListener('pointerup', () => { seeking = false; });
  document.addEventListener('keydown', (e) => {
    if (e.target instanceof HTMLSelectElement) return;
    if (e.key === ' ') { e.preventDefault(); setPlaying(!S.playing); }
    else if (e.key === 'ArrowRight' && e.target !== slider) setFrame(S.frame + 1);
    else if (e.key === 'ArrowLeft' && e.target !== slider) setFrame(S.frame - 1);
    else if (e.key === 'Home') setFrame(0);
    else if (e.key === 'End') setFrame(R.F - 1);
  });
  window.addEventListener('resize', () => { resize(); draw(); });

  // ---- start --------------------------------------------------------------
  const picker = $('run');
  DATA.runs.forEach((r, k) => {
    const o = document.createElement('option');
    o.value = String(k);
    o.textContent = r.name + ' — ' + r.strategy + ', n = ' + r.n + ', seed ' + r.seed;
    picker.appendChild(o);
  });
  if (DATA.runs.length < 2) picker.hidden = true;
  // Optional start view from the address: #run=NAME|INDEX&t=SECONDS&follow=1&az=DEG&el=DEG&zoom=X
  const q = new URLSearchParams(location.hash.slice(1));
  let k0 = 0;
  if (q.has('run')) {
    const v = q.get('run'), byName = DATA.runs.findIndex((r) => r.name === v);
    k0 = byName >= 0 ? byName : Math.max(0, Math.min(DATA.runs.length - 1, parseInt(v, 10) || 0));
  }
  if (q.get('follow') === '1') { S.follow = true; $('follow').checked = true; }
  if (q.has('az')) S.az = (+q.get('az') || 0) * Math.PI / 180;
  if (q.has('el')) S.el = (+q.get('el') || 0) * Math.PI / 180;
  if (q.has('zoom')) S.zoom = Math.max(0.15, Math.min(6, +q.get('zoom') || 1));
  resize();
  loadRun(k0);
  if (q.has('t')) {
    const t = +q.get('t');
    let j = 0;
    while (j + 1 < R.F && R.times[j + 1] <= t) j++;
    S.frame = j; S.simT = R.times[j];
  }
  draw();
})();
