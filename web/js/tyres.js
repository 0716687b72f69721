// The Tyres view: a scenario's own tyre curves (POST /api/v1/tyres/curves, the
// core's tvsim_tire_curve(), the call the simulation makes) and, for a live
// session, each wheel's operating point moving on them.
//
// Four plots: F_x over κ and F_y over α, front and rear axle, one curve per load
// the server evaluated (by default 0.5, 1 and 1.5 times the axle's static wheel
// load). The dots are the wheels' (kappa_*, fx_*) and (alpha_*, fy_*) from the
// session's stream (the channels the session bar subscribes to, like Live); each
// wheel's curve is the plotted load nearest its current fz_*, drawn over in the
// wheel's colour, and the table says which load that is. Slip angles are the
// body's (the server's "axes": "vehicle"): positive α gives positive F_y, as the
// alpha_* channels (docs/tyres.md "Curves").

import { $, el, getJSON } from './dom.js';
import { fmt } from './units.js';

const DEG = 180 / Math.PI;
const DRAW_MS = 33;       // operating points redraw at most this often
const TRAIL_S = 1.0;      // seconds of each wheel's recent path drawn behind its dot
const WHEELS = [['fl', 'FL', 0], ['fr', 'FR', 0], ['rl', 'RL', 1], ['rr', 'RR', 1]];
const WHEEL_COLORS = { fl: '#1f5fbf', fr: '#d9480f', rl: '#2b8a3e', rr: '#862e9c' };
const LOAD_GREYS = ['#adb5bd', '#868e96', '#495057', '#343a40', '#212529'];
// Sweep choices: half-width of the slip range (κ in 1, α in deg); 100 steps each.
const KAPPA_RANGES = [0.05, 0.1, 0.3, 1];
const ALPHA_RANGES_DEG = [3, 6, 15, 30];

export function initTyres(app) {
  const state = {
    source: '',        // '' = the session in focus, else a bundled scenario's name
    key: '',           // what the curves were fetched for
    body: null,        // the last request's body
    data: null,        // the server's answer
    error: '',
    requests: 0,
    points: {},        // per wheel: {kappa, alpha, fx, fy, fz, curveFz}
    plots: [],
  };
  app.tyres = state;   // for the browser tests and devtools
  let lastDraw = 0, lastVersion = '';

  const sel = $('tyre-source');
  const kSel = $('tyre-kappa-range');
  const aSel = $('tyre-alpha-range');
  for (const k of KAPPA_RANGES) kSel.append(el('option', { value: String(k), text: `κ ±${k}` }));
  for (const a of ALPHA_RANGES_DEG) aSel.append(el('option', { value: String(a), text: `α ±${a}°` }));
  kSel.value = '0.3';
  aSel.value = '15';

  function fillSources() {
    const keep = sel.value;
    sel.textContent = '';
    const f = app.focus;
    sel.append(el('option', { value: '', text: f ? `the session in focus: ${f.label}` : 'the session in focus (none)' }));
    for (const s of app.scenarios) {
      const name = typeof s === 'string' ? s : s.name;
      if (name) sel.append(el('option', { value: name, text: `bundled: ${name}` }));
    }
    sel.value = [...sel.options].some((o) => o.value === keep) ? keep : '';
  }

  // The request naming the scenario: the session's own (its document, or its
  // bundled name and overrides), or a bundled one.
  function scenarioPart() {
    if (state.source) return { preset: state.source };
    const s = app.focus;
    if (!s) return null;
    const r = s.request;
    if (r && r.kind === 'preset') return r.overrides ? { preset: r.preset, overrides: r.overrides } : { preset: r.preset };
    if (s.doc) return { scenario: s.doc };
    if (r && r.doc) return { scenario: r.doc };
    return null;
  }

  async function refresh(force) {
    const part = scenarioPart();
    const k = Number(kSel.value), a = Number(aSel.value) / DEG;
    const body = part && { ...part, kappa: { min: -k, max: k, step: k / 50 }, alpha: { min: -a, max: a, step: a / 50 } };
    const key = JSON.stringify(body) + (state.source ? '' : `|${app.focus ? app.focus.id : ''}`);
    if (!force && key === state.key) return;
    state.key = key;
    if (!body) {
      state.data = null;
      state.error = 'No session in focus: start one in Start, or pick a bundled scenario above.';
      build();
      return;
    }
    state.requests++;
    state.body = body;
    $('tyre-status').textContent = 'loading the tyre curves…';
    let r;
    try {
      r = await getJSON('/api/v1/tyres/curves', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
    } catch (e) {
      r = { ok: false, body: { error: { message: String(e && e.message || e) } } };
    }
    if (key !== state.key) return; // a newer request went out meanwhile
    state.data = r.ok ? r.body : null;
    state.error = r.ok ? '' : (r.body && r.body.error ? r.body.error.message : `HTTP ${r.status}`);
    build();
  }

  function destroyPlots() {
    for (const p of state.plots) { p.ro.disconnect(); p.u.destroy(); }
    state.plots = [];
  }

  function axleInfo(ax) {
    const t = ax.tir ? `${ax.tir.version} from .tir (FNOMIN ${fmt(ax.tir.fnomin)} N)` : `${ax.model} (μ ${fmt(ax.params.mu)}, C_α/F_z ${fmt(ax.params.cornering_stiffness)} /rad)`;
    return `${ax.axle === 'front' ? 'Front' : 'Rear'}: ${t}; static wheel load ${fmt(ax.static_load)} N`;
  }

  function build() {
    destroyPlots();
    const box = $('tyre-plots');
    box.textContent = '';
    const d = state.data;
    $('tyre-status').textContent = state.error || '';
    $('tyre-status').classList.toggle('error', !!state.error);
    $('tyre-info').textContent = d ? d.axles.map(axleInfo).join(' · ') : '';
    if (!d) { renderTable(); return; }
    for (const ax of d.axles) {
      const axle = ax.axle === 'front' ? 0 : 1;
      for (const kind of ['fx', 'fy']) makePlot(box, d, ax, axle, kind);
    }
    renderTable();
    lastVersion = '';
  }

  function makePlot(box, d, ax, axle, kind) {
    const lon = kind === 'fx';
    const id = `tyre-${ax.axle}-${kind}`;
    const title = `${ax.axle === 'front' ? 'Front' : 'Rear'}: ${lon ? 'F_x over κ (α = 0)' : 'F_y over α (κ = 0)'}`;
    const fig = el('figure', { class: 'plot-box', 'data-plot': id, role: 'group', 'aria-labelledby': `${id}-h` });
    fig.append(el('h3', { id: `${id}-h`, text: title }));
    const holder = el('div');
    fig.append(holder);
    box.append(fig);
    const fam = lon ? ax.longitudinal : ax.lateral;
    const x = lon ? d.kappa : d.alpha.map((v) => v * DEG);
    const data = [x, ...fam.map((c) => (lon ? c.fx : c.fy))];
    const wheels = WHEELS.filter((w) => w[2] === axle);
    const width = () => Math.max(240, holder.clientWidth || 400);
    const opts = {
      width: width(),
      height: 240,
      legend: { live: false },
      cursor: { drag: { x: true, y: false, setScale: true } },
      scales: { x: { time: false } },
      axes: [
        { label: lon ? 'κ (–)' : 'α (deg)', labelSize: 16, size: 34 },
        { label: lon ? 'F_x (N)' : 'F_y (N)', labelSize: 16, size: 56 },
      ],
      series: [
        { label: lon ? 'κ' : 'α' },
        ...fam.map((c, i) => ({ label: `F_z ${fmt(c.fz)} N`, stroke: LOAD_GREYS[Math.min(i, LOAD_GREYS.length - 1)], width: 1.5, points: { show: false } })),
      ],
      hooks: { draw: [(u) => drawPoints(u, wheels, fam, lon)] },
    };
    const u = new uPlot(opts, data, holder);
    const ro = new ResizeObserver(() => u.setSize({ width: width(), height: 240 }));
    ro.observe(holder);
    fig.dataset.curves = String(fam.length);
    fig.dataset.dots = '0';
    state.plots.push({ u, ro, fig, lon, axle, fam });
  }

  // The curve index whose load is nearest fz.
  function nearest(fam, fz) {
    let best = 0;
    for (let i = 1; i < fam.length; i++) if (Math.abs(fam[i].fz - fz) < Math.abs(fam[best].fz - fz)) best = i;
    return best;
  }

  // The wheels' operating points (and their last TRAIL_S seconds) over the curves;
  // each wheel's nearest-load curve drawn over in its colour.
  function drawPoints(u, wheels, fam, lon) {
    const s = state.source ? null : app.focus;
    const st = s && s.store;
    const fig = u.root.closest('figure');
    let dots = 0;
    if (st && st.has('fz_fl')) {
      const { ctx } = u;
      const dpr = devicePixelRatio;
      ctx.save();
      ctx.beginPath();
      ctx.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
      ctx.clip();
      for (const [w] of wheels) {
        const xs = st.col(lon ? `kappa_${w}` : `alpha_${w}`), ys = st.col(lon ? `fx_${w}` : `fy_${w}`), fzs = st.col(`fz_${w}`);
        const n = xs ? xs.length : 0;
        if (!n) continue;
        const k = lon ? 1 : DEG;
        const ci = nearest(fam, fzs[n - 1]);
        // The wheel's curve: the nearest plotted load.
        const cx = u.data[0], cy = u.data[ci + 1];
        ctx.strokeStyle = WHEEL_COLORS[w];
        ctx.globalAlpha = 0.55;
        ctx.lineWidth = 3 * dpr;
        ctx.beginPath();
        for (let i = 0; i < cx.length; i++) {
          const px = u.valToPos(cx[i], 'x', true), py = u.valToPos(cy[i], 'y', true);
          if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py);
        }
        ctx.stroke();
        // The trail: the last TRAIL_S seconds, fading.
        const m = Math.min(n, Math.max(1, Math.round(TRAIL_S * (s.sampleRate || 50))));
        ctx.fillStyle = WHEEL_COLORS[w];
        for (let j = n - m; j < n - 1; j++) {
          ctx.globalAlpha = 0.15 + 0.35 * (j - (n - m)) / m;
          ctx.beginPath();
          ctx.arc(u.valToPos(xs[j] * k, 'x', true), u.valToPos(ys[j], 'y', true), 2 * dpr, 0, 2 * Math.PI);
          ctx.fill();
        }
        ctx.globalAlpha = 1;
        ctx.strokeStyle = '#fff';
        ctx.lineWidth = 1.5 * dpr;
        ctx.beginPath();
        ctx.arc(u.valToPos(xs[n - 1] * k, 'x', true), u.valToPos(ys[n - 1], 'y', true), 5 * dpr, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
        dots++;
      }
      ctx.restore();
    }
    if (fig) fig.dataset.dots = String(dots);
  }

  // The wheels' operating points now, and the curve each is drawn against.
  function renderTable() {
    const tb = $('tyre-points').tBodies[0];
    const s = state.source ? null : app.focus;
    const st = s && s.store;
    const d = state.data;
    const note = $('tyre-points-note');
    if (!st || !d) {
      tb.textContent = '';
      state.points = {};
      note.textContent = state.source ? 'A bundled scenario\'s curves: pick "the session in focus" to see a running session\'s wheels on them.' : '';
      return;
    }
    if (!st.has('fz_fl')) {
      tb.textContent = '';
      state.points = {};
      note.textContent = 'This session has no per-wheel channels (the single-track body uses only the tyres\' cornering stiffness): curves only.';
      return;
    }
    note.textContent = 'Dots: each wheel\'s (κ, F_x) and (α, F_y) now, with its last second as a trail; its curve is the plotted load nearest its F_z (the coloured overlay). α is the body\'s slip angle, the alpha_* channel.';
    if (tb.rows.length !== 4) {
      tb.textContent = '';
      for (const [w, label] of WHEELS) {
        const tr = el('tr', { 'data-wheel': w });
        tr.append(el('th', { scope: 'row', text: label, style: `color:${WHEEL_COLORS[w]}` }));
        for (let i = 0; i < 6; i++) tr.append(el('td'));
        tb.append(tr);
      }
    }
    for (const [w, , axle] of WHEELS) {
      const v = (c) => st.last(`${c}_${w}`);
      const fam = axle === 0 ? d.axles[0].longitudinal : d.axles[1].longitudinal;
      const fz = v('fz');
      const curveFz = fz === undefined ? undefined : fam[nearest(fam, fz)].fz;
      const p = { fz, kappa: v('kappa'), alpha: v('alpha'), fx: v('fx'), fy: v('fy'), curveFz };
      state.points[w] = p;
      const cells = [p.fz, p.kappa, p.alpha === undefined ? undefined : p.alpha * DEG, p.fx, p.fy, p.curveFz];
      const tr = tb.querySelector(`tr[data-wheel="${w}"]`);
      cells.forEach((c, i) => { tr.cells[i + 1].textContent = fmt(c, 3, false); });
    }
  }

  // One animation frame while Tyres is shown.
  function tick(now) {
    if (now - lastDraw < DRAW_MS) return;
    lastDraw = now;
    const s = state.source ? null : app.focus;
    const version = s && s.store ? `${s.id}|${s.store.version}` : 'none';
    if (version === lastVersion) return;
    lastVersion = version;
    for (const p of state.plots) p.u.redraw(false, false);
    renderTable();
  }

  function shown() {
    fillSources();
    refresh(false);
  }

  sel.addEventListener('change', () => { state.source = sel.value; refresh(false); });
  kSel.addEventListener('change', () => refresh(false));
  aSel.addEventListener('change', () => refresh(false));
  $('tyre-reload').addEventListener('click', () => refresh(true));

  return { shown, tick, focusChanged: () => { if (app.activeTab === 'tyres') shown(); } };
}
