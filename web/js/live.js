// The Live view: the focused session's plots (PLOT_DEFS plus "any channel"), the
// readouts, the top view, and the time-window controls shared by all its plots.

import { $, el } from './dom.js';
import { PLOT_DEFS, Plot, FRAME_BUDGET_MS, resolveSeries, sliceSession, unitsFor, seriesColor } from './plots.js';
import { displayUnit, fmt } from './units.js';
import { inputMeta } from './inputs.js';
import { drawTopView } from './topview.js';

const READOUT_MS = 100, TOPVIEW_MS = 33;

// [channel, label, how]: the unit is the page's choice for the channel's SI unit
// (units.js). how 'magnitude': the TV brake's transmitted torque is signed by its
// slip (docs/scenario.md, element channels), while tv_brake commands a
// magnitude: the readout shows |T| so it reads as the command does.
const READOUTS = [
  ['t', 'Time'],
  ['vx', 'Speed'],
  ['yaw_rate', 'Yaw rate'],
  ['yaw_rate_ref', 'Yaw rate reference'],
  ['beta', 'Sideslip'],
  ['ay', 'Lateral acc.'],
  ['steer', 'Steering (road wheel)'],
  ['torque_fl', 'Torque FL'],
  ['torque_fr', 'Torque FR'],
  ['torque_rl', 'Torque RL'],
  ['torque_rr', 'Torque RR'],
  ['yaw_moment', 'Yaw moment'],
  ['split_rear', 'Rear split (right)'],
  ['brake_tv', 'TV brake |T| (as tv_brake)', 'magnitude'],
  ['power_drive', 'Drive power'],
  ['energy', 'Energy'],
  ['omega_left', 'Rig ω left'],
  ['omega_right', 'Rig ω right'],
  ['torque_left', 'Rig torque left'],
  ['torque_right', 'Rig torque right'],
];

export function initLive(app) {
  let plotsFor = null; // the session the plots were built for
  let rr = 0;          // round-robin start among the plots
  let lastReadout = 0, lastTop = '', lastTopT = 0;

  function rebuild(force) {
    const s = app.focus;
    if (!force && plotsFor === s) return;
    plotsFor = s;
    for (const p of app.livePlots) p.destroy();
    app.livePlots = [];
    const box = $('live-plots');
    box.textContent = '';
    if (!s) { box.append(el('p', { class: 'muted', text: 'No session. Start one in Start.' })); return; }
    const rig = !s.channels.some((c) => c.name === 'x');
    const chans = s.channels.filter((c) => s.subscribed.includes(c.name));
    for (const def of PLOT_DEFS) {
      const series = resolveSeries(def, chans);
      if (!series.length) continue;
      if (def.rigOnly && !rig) continue;
      const p = new Plot(box, { id: def.id, title: def.title, view: app.liveView, syncKey: 'live', minSpan: def.minSpan, fixed: def.fixed, yLabel: def.yLabel });
      const names = series.map((x) => x.name);
      const units = unitsFor(s, names);
      p.ensure(series.map((x, i) => ({ label: x.label, color: seriesColor(x.name, i), unit: units[i].unit, axis: x.axis })));
      p.names = names; p.units = units; p.session = s;
      p.markers = s.markers;
      app.livePlots.push(p);
    }
    // One plot of any channel, picked from a list (later channels included).
    const p = new Plot(box, { id: 'any', title: 'Any channel', view: app.liveView, syncKey: 'live' });
    const sel = el('select', { id: 'any-channel', 'aria-label': 'Channel for the "Any channel" plot' });
    for (const c of chans) if (c.name !== 't') sel.append(el('option', { value: c.name, text: `${c.name} (${displayUnit(c.name, c.unit).unit})` }));
    sel.value = chans.some((c) => c.name === 'ax') ? 'ax' : sel.value;
    p.h.append(' ', sel);
    const setAny = () => {
      const n = sel.value;
      const u = unitsFor(s, [n]);
      p.names = [n]; p.units = u; p.session = s;
      p.ensure([{ label: n, color: '#0b7285', unit: u[0].unit, axis: 'y' }]);
    };
    sel.addEventListener('change', setAny);
    setAny();
    p.markers = s.markers;
    app.livePlots.push(p);
    // Hidden, moved and large plots and the channel as the user left them (js/layout.js).
    if (app.layout) app.layout.applyLive(app.livePlots, box);
    buildReadouts();
  }

  // Redraws the plots whose data or window moved, round-robin within a time
  // budget per animation frame, so that many sessions streaming at 50 frames/s
  // never make the page miss its frames: a plot skipped now is drawn on the next.
  function updatePlots() {
    const s = app.focus;
    if (!s || !s.store) return;
    const st = s.store;
    const t = st.col('t');
    const tmin = t.length ? t[0] : 0, tmax = t.length ? t[t.length - 1] : 0;
    const range = app.liveView.range(tmin, tmax, s.duration);
    const key = `${st.version}|${app.liveView.version}|${range[0]}|${range[1]}`;
    const t0 = performance.now();
    const plots = app.livePlots;
    for (let k = 0; k < plots.length; k++) {
      const p = plots[(rr + k) % plots.length];
      if (!p.names) continue;
      if (!p.stale(key)) { p.box.dataset.points = String(st.total); continue; }
      if (performance.now() - t0 > FRAME_BUDGET_MS) { rr = (rr + k) % plots.length; break; }
      p.markers = s.markers;
      const { x, ys } = sliceSession(st, p.names, range, p.units);
      p.set([x, ...ys], range, key, st.total);
    }
    $('win-info').textContent = `${fmt(range[0])} … ${fmt(range[1])} s · ${st.length} samples kept${s.dropped ? ` · ${s.dropped} frames dropped` : ''}`;
    $('win-follow').setAttribute('aria-pressed', String(app.liveView.follow));
    $('win-follow').textContent = app.liveView.follow ? 'Following' : 'Follow';
  }

  function buildReadouts() {
    const dl = $('readouts');
    dl.textContent = '';
    const s = app.focus;
    if (!s) return;
    for (const [ch, label] of READOUTS) {
      if (!s.store.has(ch)) continue;
      const unit = displayUnit(ch, s.unit(ch)).unit;
      dl.append(el('dt', { id: `ro-l-${ch}`, text: label }), el('dd', { id: `ro-${ch}`, 'data-channel': ch, 'aria-labelledby': `ro-l-${ch}` }, el('span', { class: 'v', text: '–' }), el('span', { class: 'u', text: unit })));
    }
  }

  function updateReadouts() {
    const s = app.focus;
    if (!s || !s.store) return;
    // A slider the user has not moved follows the scenario's own value when the
    // session has a channel of that name (the steering of a manoeuvre).
    for (const r of document.querySelectorAll('#drive-controls input[type=range][data-input]')) {
      const name = r.dataset.input;
      if (s.touched.has(name) || !s.store.has(name)) continue;
      const m = inputMeta(name, s.inputInfo && s.inputInfo.find((i) => i.name === name));
      const v = s.store.last(name);
      if (!m || m.generic || !Number.isFinite(v)) continue;
      r.value = String(v * m.k);
      const out = document.getElementById(`${r.id}-out`);
      if (out) out.textContent = `scenario's ${(v * m.k).toFixed(2)} ${m.unit}`;
      r.setAttribute('aria-valuetext', `as the scenario sets it: ${(v * m.k).toFixed(2)} ${m.unit}`);
    }
    for (const [ch, , how] of READOUTS) {
      const dd = document.getElementById(`ro-${ch}`);
      if (!dd) continue;
      const v = s.store.last(ch);
      if (v === undefined) continue;
      const d = (how === 'magnitude' ? Math.abs(v) : v) * displayUnit(ch, s.unit(ch)).k;
      const text = fmt(d, 3, false);
      dd.dataset.value = String(d);
      dd.firstChild.textContent = text;
      dd.classList.toggle('neg', text.startsWith('-') && /[1-9]/.test(text));
    }
  }

  // One animation frame while Live is shown; drawPlots: the plots' turn (30 Hz).
  function tick(now, drawPlots) {
    if (drawPlots) updatePlots();
    if (now - lastReadout > READOUT_MS) { updateReadouts(); lastReadout = now; }
    const s = app.focus;
    const key = s && s.store ? `${s.id}|${s.store.version}|${$('top-fit').checked}|${$('top-zoom').value}` : 'none';
    if (key !== lastTop && now - lastTopT > TOPVIEW_MS) {
      lastTopT = now;
      lastTop = key;
      drawTopView($('topview'), s, { zoom: Number($('top-zoom').value), fit: $('top-fit').checked });
    }
  }

  // The time window: 5 s … all kept, follow, pan and zoom (shared by all plots).
  $('win-select').addEventListener('change', () => { app.liveView.setWindow(Number($('win-select').value)); app.liveView.setFollow(true); });
  $('win-follow').addEventListener('click', () => app.liveView.setFollow(!app.liveView.follow));
  const cur = () => { const p = app.livePlots.find((x) => x.u); return p ? [p.u.scales.x.min, p.u.scales.x.max] : [0, 10]; };
  $('win-left').addEventListener('click', () => app.liveView.pan(-0.25, cur()));
  $('win-right').addEventListener('click', () => app.liveView.pan(0.25, cur()));
  $('win-in').addEventListener('click', () => app.liveView.zoom(0.7, cur()));
  $('win-out').addEventListener('click', () => app.liveView.zoom(1.4, cur()));

  return { rebuild, tick };
}
