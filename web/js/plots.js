// Time-series plots on uPlot (from npm, loaded as the global `uPlot`).
//
// A plot is a definition (which channels, which axis) bound to one session (live
// view) or to several (compare view). Plots draw only the visible time window,
// decimated to at most MAX_POINTS per series, and only when their data or the
// window moved; the page calls update() once per animation frame. Channels are
// picked by name or pattern, so a mechanism that brings new channels (clutch_*,
// motor_*) shows up in the actuator plot without page changes.

import { displayUnit } from './units.js';
import { addExportButtons, uplotFigure } from './plotexport.js';

const MAX_POINTS = 2500;
// Time the live and compare views spend redrawing plots per animation frame (ms).
export const FRAME_BUDGET_MS = 8;
export const PALETTE = ['#1f5fbf', '#d9480f', '#2b8a3e', '#862e9c', '#c2255c', '#0b7285', '#e67700', '#495057'];
const WHEEL_COLORS = { fl: '#1f5fbf', fr: '#d9480f', rl: '#2b8a3e', rr: '#862e9c' };

// The live view's plots. `series`: [name | RegExp, axis ('y' | 'y2'), label?].
// minSpan: the least y span per axis (display units), so that numerical noise
// around a constant (a yaw moment of 1e-4 N·m) is not blown up to fill the plot.
export const PLOT_DEFS = [
  { id: 'yaw', title: 'Yaw rate and its reference', series: [['yaw_rate', 'y', 'yaw rate'], ['yaw_rate_ref', 'y', 'reference']], minSpan: { y: 2 } },
  { id: 'slip', title: 'Sideslip and lateral acceleration', series: [['beta', 'y', 'sideslip β'], ['ay', 'y2', 'lateral acc.']], minSpan: { y: 0.5, y2: 0.5 } },
  { id: 'wspeed', title: 'Wheel speeds', series: [['omega_fl'], ['omega_fr'], ['omega_rl'], ['omega_rr']], minSpan: { y: 1 } },
  { id: 'wtorque', title: 'Wheel torques', series: [['torque_fl'], ['torque_fr'], ['torque_rl'], ['torque_rr']], minSpan: { y: 10 } },
  { id: 'split', title: 'Torque split per axle (right wheel share)', series: [['split_front'], ['split_rear']], fixed: { y: [0, 1] }, yLabel: 'right share' }, // a short label: it must fit the plot's height
  { id: 'act', title: 'Actuators (commands and saturation)', series: [[/^(brake_tv|clutch_.+|motor_.+|tv_.+)$/]], minSpan: { y: 10 } },
  { id: 'ymoment', title: 'Yaw moment from the torque difference', series: [['yaw_moment']], minSpan: { y: 20 } },
  // Power in two groups: the flow (drive, battery, total loss; energies on y2) and
  // the losses by where they arise (every other power_* channel).
  { id: 'power', title: 'Power flow and energy', series: [['power_drive', 'y', 'drive'], ['power_battery', 'y', 'battery'], ['power_loss', 'y', 'losses (total)'], ['energy', 'y2', 'energy'], ['energy_dissipated', 'y2', 'dissipated'], ['energy_battery', 'y2', 'battery energy']], minSpan: { y: 1, y2: 1 } },
  { id: 'losses', title: 'Power losses by source', series: [[/^power_(?!drive$|battery$|loss$).+$/, 'y']], minSpan: { y: 1 } },
  { id: 'speed', title: 'Speed', series: [['vx', 'y', 'vx']], minSpan: { y: 2 } },
  // Rig mode (a driveline on a bench).
  { id: 'rigw', title: 'Rig: output speeds', series: [['omega_left'], ['omega_right']], minSpan: { y: 1 } },
  { id: 'rigt', title: 'Rig: output torques', series: [['torque_left'], ['torque_right']], minSpan: { y: 1 } },
  { id: 'links', title: 'Rig: link speeds', series: [[/^link\..+\.omega$/]], rigOnly: true, minSpan: { y: 1 } },
];

// The channels a definition uses, among the session's channels.
export function resolveSeries(def, channels) {
  const out = [];
  const names = channels.map((c) => c.name);
  for (const [sel, axis = 'y', label] of def.series) {
    for (const n of names) {
      if ((typeof sel === 'string' && n === sel) || (sel instanceof RegExp && sel.test(n))) {
        if (!out.some((s) => s.name === n)) out.push({ name: n, axis, label: label || n });
      }
    }
  }
  return out;
}

function seriesColor(name, i) {
  const m = /_(fl|fr|rl|rr)$/.exec(name);
  if (m) return WHEEL_COLORS[m[1]];
  return PALETTE[i % PALETTE.length];
}

// The shared time window of a group of plots: following the newest sample with a
// width, or a fixed range the user zoomed or panned to.
export class TimeView {
  constructor(win = 10) {
    this.win = win;
    this.follow = true;
    this.min = 0;
    this.max = win;
    this.version = 0;
    this.onchange = null;
  }
  changed() { this.version++; if (this.onchange) this.onchange(this); }
  setWindow(w) { this.win = w; this.changed(); }
  setFollow(f) { this.follow = f; this.changed(); }
  zoomTo(min, max) {
    if (!(max > min)) return;
    this.follow = false; this.min = min; this.max = max; this.changed();
  }
  // duration: the run's length; a window wider than the run shows the whole run.
  range(tmin, tmax, duration) {
    if (this.follow) {
      const win = duration > 0 && this.win ? Math.min(this.win, duration) : this.win;
      if (!win) return [tmin, Math.max(tmax, tmin + 1e-3)];
      const lo = Math.max(tmin, tmax - win);
      return [lo, Math.max(lo + win, tmax)];
    }
    return [this.min, this.max];
  }
  pan(frac, cur) {
    const [a, b] = cur;
    const d = (b - a) * frac;
    this.zoomTo(a + d, b + d);
  }
  zoom(factor, cur, at) {
    const [a, b] = cur;
    const c = at === undefined ? (a + b) / 2 : at;
    this.zoomTo(c - (c - a) * factor, c + (b - c) * factor);
  }
}

// Draws vertical markers at event times (controls, phases, saturation, errors).
function markerPlugin(getMarkers) {
  return {
    hooks: {
      draw: [(u) => {
        const marks = getMarkers();
        if (!marks || !marks.length) return;
        const { ctx } = u;
        const { left, top, width, height } = u.bbox;
        const xmin = u.scales.x.min, xmax = u.scales.x.max;
        ctx.save();
        ctx.lineWidth = 1 * devicePixelRatio;
        ctx.setLineDash([4 * devicePixelRatio, 3 * devicePixelRatio]);
        for (const m of marks) {
          if (m.t < xmin || m.t > xmax) continue;
          const x = Math.round(u.valToPos(m.t, 'x', true));
          ctx.strokeStyle = m.color;
          ctx.beginPath();
          ctx.moveTo(x, top);
          ctx.lineTo(x, top + height);
          ctx.stroke();
        }
        ctx.restore();
        void left; void width;
      }],
    },
  };
}

// One plot: a definition shown for one or more sessions.
export class Plot {
  constructor(container, { title, id, view, syncKey, height = 190, minSpan = {}, fixed = {}, yLabel }) {
    this.yLabel = yLabel; // the y axis's label, when its unit alone says nothing ("–")
    this.minSpan = minSpan;
    this.fixed = fixed;
    this.box = document.createElement('figure');
    this.box.className = 'plot-box';
    this.box.dataset.plot = id;
    this.box.dataset.points = '0';
    this.box.setAttribute('role', 'group');
    this.h = document.createElement('h3');
    this.h.textContent = title;
    this.h.id = `plot-h-${id}`;
    this.box.setAttribute('aria-labelledby', this.h.id);
    this.box.appendChild(this.h);
    this.holder = document.createElement('div');
    this.box.appendChild(this.holder);
    // PNG and SVG of what the plot shows (js/plotexport.js).
    addExportButtons(this.box, { name: () => this.fileName(), title: () => this.titleText(), getSVG: () => uplotFigure(this.u, this.titleText(), this.markers) });
    container.appendChild(this.box);
    this.id = id;
    this.view = view;
    this.syncKey = syncKey;
    this.height = height;
    this.u = null;
    this.sig = '';
    this.lastKey = '';
    this.markers = [];
    this.points = 0;
    this.ro = new ResizeObserver(() => {
      if (this.u) this.u.setSize({ width: this.width(), height: this.height });
    });
    this.ro.observe(this.holder);
    // Plots scrolled out of sight are not redrawn (they catch up when they return).
    this.visible = true;
    this.io = new IntersectionObserver((entries) => {
      for (const e of entries) this.visible = e.isIntersecting;
      if (this.visible) this.lastKey = '';
    });
    this.io.observe(this.box);
  }

  // The title as shown, with a channel picked in the heading ("Any channel: ax").
  titleText() {
    return [...this.h.childNodes].map((n) => (n.tagName === 'SELECT' ? n.value : n.textContent)).join('').replace(/\s+/g, ' ').trim();
  }

  // The file name of a saved plot: the session (or B − A of two), then the plot.
  fileName() {
    const who = this.session ? this.session.label : this.a && this.b ? `${this.b.label} minus ${this.a.label}` : '';
    return [who, this.channel ? `${this.id} ${this.channel}` : this.id].filter(Boolean).join(' ');
  }

  width() { return Math.max(200, this.holder.clientWidth || this.box.clientWidth - 12 || 400); }

  destroy() {
    this.ro.disconnect();
    this.io.disconnect();
    if (this.u) this.u.destroy();
    this.box.remove();
  }

  // (Re)creates the uPlot when the series change. series: [{label, color, unit, axis}]
  ensure(series) {
    const sig = JSON.stringify(series.map((s) => [s.label, s.color, s.unit, s.axis]));
    if (sig === this.sig && this.u) return;
    this.sig = sig;
    if (this.u) { this.u.destroy(); this.u = null; }
    this.holder.textContent = '';
    if (!series.length) {
      const p = document.createElement('p');
      p.className = 'empty';
      p.textContent = 'no such channels in this session';
      this.holder.appendChild(p);
      return;
    }
    const yUnit = (series.find((s) => s.axis === 'y') || series[0]).unit;
    const y2 = series.find((s) => s.axis === 'y2');
    const view = this.view;
    const opts = {
      width: this.width(),
      height: this.height,
      pxAlign: 0,
      legend: { live: true },
      cursor: {
        sync: this.syncKey ? { key: this.syncKey } : undefined,
        drag: { x: true, y: false, setScale: false },
        bind: {
          dblclick: () => () => { view.setFollow(true); return null; },
        },
      },
      scales: { x: { time: false }, y: { range: this.yRange('y') }, y2: { range: this.yRange('y2') } },
      axes: [
        { label: 't (s)', labelSize: 16, size: 34 },
        { label: this.yLabel || yUnit, labelSize: 16, size: 52, scale: 'y' },
        ...(y2 ? [{ label: y2.unit, labelSize: 16, size: 52, scale: 'y2', side: 1, grid: { show: false } }] : []),
      ],
      series: [
        { label: 't', value: (u, v) => (v == null ? '–' : v.toFixed(2)) },
        ...series.map((s) => ({
          label: `${s.label} (${s.unit})`,
          stroke: s.color,
          width: 1.5,
          scale: s.axis === 'y2' ? 'y2' : 'y',
          spanGaps: true,
          points: { show: false },
          value: (u, v) => (v == null ? '–' : Math.abs(v) >= 100 ? v.toFixed(1) : v.toFixed(3)),
        })),
      ],
      hooks: {
        setSelect: [(u) => {
          if (u.select.width > 4) {
            const a = u.posToVal(u.select.left, 'x');
            const b = u.posToVal(u.select.left + u.select.width, 'x');
            view.zoomTo(a, b);
          }
          u.setSelect({ left: 0, top: 0, width: 0, height: 0 }, false);
        }],
        ready: [(u) => {
          u.over.addEventListener('wheel', (e) => {
            e.preventDefault();
            const cur = [u.scales.x.min, u.scales.x.max];
            if (e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY)) {
              view.pan(Math.sign(e.deltaX || e.deltaY) * 0.1, cur);
            } else {
              const at = u.posToVal(e.offsetX, 'x');
              view.zoom(e.deltaY < 0 ? 0.8 : 1.25, cur, at);
            }
          }, { passive: false });
        }],
      },
      plugins: [markerPlugin(() => this.markers)],
    };
    const empty = [[], ...series.map(() => [])];
    this.u = new uPlot(opts, empty, this.holder);
    this.lastKey = '';
  }

  // A y range function: the data's range with 5 % headroom, at least minSpan wide.
  yRange(axis) {
    return (u, min, max) => {
      if (this.fixed[axis]) return this.fixed[axis].slice();
      if (min === null || max === null || !Number.isFinite(min) || !Number.isFinite(max)) return [0, 1];
      const want = this.minSpan[axis] || 1e-6;
      let span = max - min;
      if (span < want) {
        const mid = (min + max) / 2;
        min = mid - want / 2; max = mid + want / 2; span = want;
      }
      return [min - span * 0.05, max + span * 0.05];
    };
  }

  // data: [x, ...ys]; range: [xmin, xmax]; key: changes when anything changed.
  // Whether set() would redraw (the page skips slicing data for plots that would not).
  stale(key) { return !!this.u && this.visible && key !== this.lastKey; }

  set(data, range, key, points) {
    if (!this.u) return;
    this.box.dataset.points = String(points);
    if (key === this.lastKey || !this.visible) return;
    this.lastKey = key;
    this.points = points;
    this.box.dataset.drawn = String(data[0].length);
    this.u.batch(() => {
      this.u.setData(data, false);
      this.u.setScale('x', { min: range[0], max: range[1] });
    });
  }

  // The newest value of series i (1-based, as in uPlot's data) in what is drawn.
  lastValue(i) {
    if (!this.u) return undefined;
    const d = this.u.data[i];
    return d && d.length ? d[d.length - 1] : undefined;
  }
}

// Slices [x0, x1] of one session's store, decimated, scaled to display units.
export function sliceSession(store, names, range, units) {
  const t = store.col('t');
  if (!t || !t.length) return { x: [], ys: names.map(() => []) };
  const i0 = Math.max(0, store.lowerBound(range[0]) - 1);
  const i1 = Math.min(t.length, store.lowerBound(range[1]) + 1);
  const n = Math.max(0, i1 - i0);
  const stride = Math.max(1, Math.ceil(n / MAX_POINTS));
  const m = Math.ceil(n / stride);
  const x = new Float64Array(m);
  for (let i = 0, k = i0; i < m; i++, k += stride) x[i] = t[k];
  const ys = names.map((name, j) => {
    const c = store.col(name);
    const y = new Float64Array(m);
    const kf = units[j].k;
    if (c) for (let i = 0, k = i0; i < m; i++, k += stride) y[i] = c[k] * kf;
    return y;
  });
  return { x, ys };
}

// Merges several sessions' (x, y) onto the union of their times (compare view).
export function mergeSessions(parts) {
  const idx = parts.map(() => 0);
  const x = [];
  const ys = parts.map(() => []);
  const eps = 1e-9;
  for (;;) {
    let tmin = Infinity;
    for (let p = 0; p < parts.length; p++) {
      const px = parts[p].x;
      if (idx[p] < px.length && px[idx[p]] < tmin) tmin = px[idx[p]];
    }
    if (tmin === Infinity) break;
    x.push(tmin);
    for (let p = 0; p < parts.length; p++) {
      const px = parts[p].x;
      if (idx[p] < px.length && Math.abs(px[idx[p]] - tmin) <= eps) {
        ys[p].push(parts[p].y[idx[p]]);
        idx[p]++;
      } else {
        ys[p].push(null);
      }
    }
  }
  return { x, ys };
}

export function unitsFor(session, names) {
  return names.map((n) => {
    const ch = session.channels.find((c) => c.name === n);
    return displayUnit(n, ch ? ch.unit : '');
  });
}

export { seriesColor };
