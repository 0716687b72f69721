// The Compare view: two runs A and B (sessions of this page, running or
// finished). For each chosen channel, a plot of A and B overlaid (or of every
// session) and a plot of the difference B − A on A's sample times (B
// interpolated linearly between its samples); and the core's KPIs of both runs
// side by side with the change, in percent and absolute.

import { $, el } from './dom.js';
import { Plot, FRAME_BUDGET_MS, sliceSession, mergeSessions, unitsFor } from './plots.js';
import { displayUnit, fmt } from './units.js';
import { replayDoc } from './downloads.js';
import { loadLayout, saveLayout } from './layout.js';

const DEFAULT_CHANNELS = ['yaw_rate', 'beta', 'yaw_moment', 'torque_rr'];
const RECHECK_MS = 500;
const DIFF_COLOR = '#c2255c';

// ------------------------------------------------------------ pure helpers

// B − A on A's times: B's value at each of A's times by linear interpolation
// between B's neighbouring samples; null where A's time lies outside B's
// samples or either value is not finite (so the plot leaves a gap, never
// extrapolates). ax, bx ascending.
export function differenceOnA(ax, ay, bx, by) {
  const n = ax.length;
  const d = new Array(n);
  let j = 0;
  const m = bx.length;
  for (let i = 0; i < n; i++) {
    const t = ax[i];
    if (!m || t < bx[0] || t > bx[m - 1]) { d[i] = null; continue; }
    while (j < m - 2 && bx[j + 1] < t) j++;
    while (j > 0 && bx[j] > t) j--;
    let yb;
    if (bx[j] === t || m === 1) yb = by[j];
    else {
      const t0 = bx[j], t1 = bx[j + 1];
      yb = t1 > t0 ? by[j] + (t - t0) / (t1 - t0) * (by[j + 1] - by[j]) : by[j + 1];
    }
    const v = yb - ay[i];
    d[i] = Number.isFinite(v) ? v : null;
  }
  return d;
}

// A KPI in display units: the page's one choice (js/units.js), as Live shows it.
export const kpiUnit = (name, unit) => displayUnit(name, unit);

// Below this |A| (in the KPI's SI unit: 1e-6 rad, N·m, J, s, ...) A is round-off
// of a quantity that is zero (a yaw moment with the controller off, a slip that
// never came): a percent of it would be noise, so the change column says "A ≈ 0"
// and B − A stands (web/README.md, Compare).
export const PERCENT_FLOOR = 1e-6;

// A KPI as the core writes it: {value, unit}, a plain boolean (pass/fail), null
// (the run did not reach it) or {value: null, not_evaluated: why}.
export function kpiValue(v) {
  if (v === null || v === undefined) return { kind: 'none', why: '' };
  if (typeof v === 'boolean') return { kind: 'bool', value: v };
  if (typeof v === 'number') return Number.isFinite(v) ? { kind: 'num', value: v, unit: '' } : { kind: 'none', why: '' };
  if (typeof v === 'object') {
    if (typeof v.value === 'boolean') return { kind: 'bool', value: v.value, unit: v.unit || '' };
    if (typeof v.value === 'number' && Number.isFinite(v.value)) return { kind: 'num', value: v.value, unit: v.unit || '' };
    return { kind: 'none', why: typeof v.not_evaluated === 'string' ? v.not_evaluated : '', unit: v.unit || '' };
  }
  return { kind: 'none', why: '' };
}

// The rows of the side-by-side table: every KPI of A (in A's order), then those
// only B has. Each row: name, display unit, A and B as text, the absolute change
// B − A and the change in percent of |A| (none when |A| < PERCENT_FLOOR: the absolute change
// says it), and why a value was not evaluated.
export function kpiRows(ka, kb) {
  const names = [...Object.keys(ka || {}), ...Object.keys(kb || {}).filter((k) => !(ka && k in ka))];
  return names.map((name) => {
    const a = kpiValue(ka && ka[name]), b = kpiValue(kb && kb[name]);
    const row = { name, unit: '', a: '', b: '', delta: '–', percent: '–', deltaValue: null, percentValue: null, notEvaluated: [] };
    const u = kpiUnit(name, a.unit || b.unit || '');
    row.unit = u.unit;
    const text = (x, which) => {
      if (x.kind === 'num') return fmt(x.value * u.k);
      if (x.kind === 'bool') return x.value ? 'yes' : 'no';
      row.notEvaluated.push(x.why ? `${which}: ${x.why}` : which);
      return 'not evaluated';
    };
    row.a = text(a, 'A');
    row.b = text(b, 'B');
    if (a.kind === 'num' && b.kind === 'num') {
      row.deltaValue = (b.value - a.value) * u.k;
      row.delta = signed(row.deltaValue);
      if (Math.abs(a.value) >= PERCENT_FLOOR) {
        row.percentValue = (b.value - a.value) / Math.abs(a.value) * 100;
        row.percent = `${signed(row.percentValue)} %`;
      } else row.percent = a.value === 0 ? 'A is 0' : 'A ≈ 0';
    } else if (a.kind === 'bool' && b.kind === 'bool') {
      row.delta = a.value === b.value ? 'same' : 'changed';
    }
    return row;
  });
}

function signed(v) {
  const s = fmt(v);
  return v > 0 ? `+${s}` : s;
}

// ------------------------------------------------------------ the view

export function initCompare(app) {
  let sig = '';     // the runs and channels the plots were built for
  let rr = 0;       // round-robin start among the plots
  let lastCheck = 0;
  const kpiCache = new Map(); // session id -> {key, kpis | error, tEnd, pending}
  app.cmpDiffPlots = [];
  app.cmpKpis = { a: null, b: null, rows: [] };

  const runA = () => app.sessions.get($('cmp-a').value) || null;
  const runB = () => app.sessions.get($('cmp-b').value) || null;
  const overlaid = () => ($('cmp-all').checked ? [...app.sessions.values()] : [...new Set([runA(), runB()].filter(Boolean))]);

  // The channels both A and B stream (every session's, when only one run exists).
  function channels() {
    const a = runA(), b = runB();
    const of = (s) => new Map(s.channels.filter((c) => c.name !== 't' && s.subscribed && s.subscribed.includes(c.name)).map((c) => [c.name, c.unit]));
    if (!a && !b) return new Map();
    if (!a || !b) return of(a || b);
    const mb = of(b);
    return new Map([...of(a)].filter(([n]) => mb.has(n)));
  }

  // The A and B lists: every session this page has (running, finished or closed
  // with its samples kept).
  function fillRuns() {
    const sessions = [...app.sessions.values()];
    for (const [id, dflt] of [['cmp-a', 0], ['cmp-b', 1]]) {
      const sel = $(id);
      const keep = sel.value;
      sel.textContent = '';
      for (const s of sessions) sel.append(el('option', { value: s.id, text: `${s.label} (${s.closed ? 'closed' : s.state})` }));
      const ids = sessions.map((s) => s.id);
      sel.value = ids.includes(keep) ? keep : (ids[Math.min(dflt, ids.length - 1)] || '');
    }
  }

  function rebuild(force) {
    const now = [...app.sessions.values()].map((s) => `${s.id}:${s.label}:${s.closed ? 'closed' : s.state}`).join('|');
    if (now !== sig.split('#')[0] || force) fillRuns();
    const names = channels();
    const full = `${now}#${$('cmp-a').value}|${$('cmp-b').value}|${$('cmp-all').checked}#${[...names.keys()].join(',')}`;
    const sels = [...document.querySelectorAll('.cmp-ch')];
    if (full !== sig) {
      sels.forEach((sel, i) => {
        const keep = sel.value;
        sel.textContent = '';
        for (const [n, u] of names) sel.append(el('option', { value: n, text: `${n} (${displayUnit(n, u).unit})` }));
        const want = [keep, savedChannels[i], DEFAULT_CHANNELS[i]].find((n) => n && names.has(n));
        sel.value = want || (sel.options[i] || sel.options[0] || {}).value || '';
      });
    }
    if (!force && full === sig) return;
    const runsChanged = full.split('#').slice(0, 2).join('#') !== sig.split('#').slice(0, 2).join('#');
    sig = full;
    for (const p of [...app.cmpPlots, ...app.cmpDiffPlots]) p.destroy();
    app.cmpPlots = [];
    app.cmpDiffPlots = [];
    const box = $('compare-plots');
    box.textContent = '';
    const a = runA(), b = runB();
    $('cmp-note').hidden = !(a && b);
    if (!app.sessions.size) {
      box.append(el('p', { class: 'muted', text: 'No runs to compare yet: start one or two sessions in Start (for example "Start TVD on + TVD off").' }));
      renderKpis();
      return;
    }
    const sessions = overlaid();
    sels.forEach((sel, i) => {
      const ch = sel.value;
      if (!ch) return;
      const unit = displayUnit(ch, names.get(ch)).unit;
      const title = $('cmp-all').checked ? `${ch}: every session` : `${ch}: A and B`;
      const p = new Plot(box, { id: `cmp${i + 1}`, title, view: app.cmpView, syncKey: 'cmp', height: 230 });
      p.channel = ch;
      const role = (s) => (s === a && s === b ? 'A = B: ' : s === a ? 'A: ' : s === b ? 'B: ' : '');
      p.ensure(sessions.map((s) => ({ label: `${role(s)}${s.label}`, color: s.color, unit, axis: 'y' })));
      p.sessions = sessions;
      app.cmpPlots.push(p);
      const d = new Plot(box, { id: `cmpd${i + 1}`, title: `${ch}: B − A`, view: app.cmpView, syncKey: 'cmp', height: 230, minSpan: { y: 1e-9 } });
      d.channel = ch;
      d.box.classList.add('diff');
      if (a && b) d.ensure([{ label: 'B − A', color: DIFF_COLOR, unit, axis: 'y' }]);
      else d.holder.append(el('p', { class: 'empty', text: 'pick two runs, A and B, for their difference' }));
      d.a = a; d.b = b;
      app.cmpDiffPlots.push(d);
    });
    if (runsChanged || force) updateKpis(false);
  }

  function updatePlots() {
    const a = runA(), b = runB();
    const shown = [...new Set([...overlaid(), a, b].filter((s) => s && s.store && s.store.length))];
    if (!shown.length || !app.cmpPlots.length) return;
    let tmin = Infinity, tmax = -Infinity;
    for (const s of shown) {
      const t = s.store.col('t');
      tmin = Math.min(tmin, t[0]);
      tmax = Math.max(tmax, t[t.length - 1]);
    }
    // Following, the window ends at the newest time both A and B have reached, so
    // that a run started later still has its difference on screen.
    if (a && b && a !== b && a.store && b.store && a.store.length && b.store.length) tmax = Math.min(a.store.last('t'), b.store.last('t'));
    const range = app.cmpView.range(tmin, tmax, Math.max(...shown.map((s) => s.duration || 0)));
    const key = shown.map((s) => `${s.id}:${s.store.version}`).join(',') + `|${app.cmpView.version}|${range}`;
    const t0 = performance.now();
    const plots = [...app.cmpPlots, ...app.cmpDiffPlots];
    for (let k = 0; k < plots.length; k++) {
      const p = plots[(rr + k) % plots.length];
      if (!p.stale(key)) continue;
      if (performance.now() - t0 > FRAME_BUDGET_MS) { rr = (rr + k) % plots.length; break; }
      if (p.sessions) {
        const parts = p.sessions.map((s) => {
          if (!s.store || !s.store.has(p.channel)) return { x: [], y: [] };
          const { x, ys } = sliceSession(s.store, [p.channel], range, unitsFor(s, [p.channel]));
          return { x, y: ys[0] };
        });
        const m = mergeSessions(parts);
        const total = p.sessions.reduce((n, s) => n + (s.store ? s.store.total : 0), 0);
        p.set([m.x, ...m.ys], range, key, total);
      } else if (p.a && p.b && p.a.store && p.b.store && p.a.store.has(p.channel) && p.b.store.has(p.channel)) {
        // A decimated to the plot's points; B at full resolution, interpolated.
        const ua = unitsFor(p.a, [p.channel]), ub = unitsFor(p.b, [p.channel]);
        const { x, ys } = sliceSession(p.a.store, [p.channel], range, ua);
        const bx = p.b.store.col('t'), bc = p.b.store.col(p.channel);
        const by = new Float64Array(bc.length);
        for (let i = 0; i < bc.length; i++) by[i] = bc[i] * ub[0].k;
        const d = differenceOnA(x, ys[0], bx, by);
        // The least y span: a thousandth of A's size, so that round-off between
        // equal runs stays a flat line at 0 instead of filling the plot.
        let amax = 0;
        for (const v of ys[0]) if (Number.isFinite(v)) amax = Math.max(amax, Math.abs(v));
        p.minSpan = { y: Math.max(1e-9, 1e-3 * amax) };
        p.set([x, d], range, key, d.reduce((n, v) => n + (v === null ? 0 : 1), 0));
      }
    }
  }

  // ---------------------------------------------------------- KPIs

  // The core's KPIs of a session: its replay scenario (its scenario with the
  // controls applied here as input tables, docs/outputs.md) up to the newest
  // sample the page has, run on the server (POST /api/v1/runs). Cached per
  // session, reset epoch, number of controls and end time.
  async function sessionKpis(s) {
    const tEnd = s.store ? s.store.last('t') : undefined;
    if (!(tEnd > 0)) return { error: 'no samples yet', tEnd: 0 };
    const key = `${s.epoch}|${s.controls.length}|${tEnd}`;
    const hit = kpiCache.get(s.id);
    if (hit && hit.key === key) return hit.pending || hit;
    const pending = (async () => {
      try {
        const doc = await replayDoc(s, async (url) => {
          const r = await fetch(url);
          if (!r.ok) throw new Error(`${url}: HTTP ${r.status}`);
          return r.json();
        });
        doc.duration = tEnd;
        const r = await fetch('/api/v1/runs', { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ scenario: doc }) });
        const j = await r.json().catch(() => null);
        if (!r.ok) return { key, tEnd, error: (j && j.error && j.error.message) || `HTTP ${r.status}` };
        return { key, tEnd, kpis: j.kpis || {} };
      } catch (e) {
        return { key, tEnd, error: String(e.message || e) };
      }
    })();
    kpiCache.set(s.id, { key, pending });
    const res = await pending;
    if (kpiCache.get(s.id) && kpiCache.get(s.id).key === key) kpiCache.set(s.id, res);
    return res;
  }

  let kpiSeq = 0;
  async function updateKpis() {
    const a = runA(), b = runB();
    const seq = ++kpiSeq;
    if (!a || !b) { app.cmpKpis = { a: null, b: null, rows: [] }; renderKpis(); return; }
    $('cmp-kpi-state').textContent = 'computing the KPIs of A and B on the server…';
    $('cmp-kpi-state').dataset.state = 'pending';
    const [ka, kb] = await Promise.all([sessionKpis(a), sessionKpis(b)]);
    if (seq !== kpiSeq) return;
    app.cmpKpis = { a: ka, b: kb, rows: ka.kpis && kb.kpis ? kpiRows(ka.kpis, kb.kpis) : [], aId: a.id, bId: b.id };
    renderKpis();
  }

  function renderKpis() {
    const thead = document.querySelector('#cmp-kpi-table thead');
    const tbody = document.querySelector('#cmp-kpi-table tbody');
    thead.textContent = '';
    tbody.textContent = '';
    const st = $('cmp-kpi-state');
    const { a, b, rows } = app.cmpKpis;
    const ra = runA(), rb = runB();
    if (!a || !b || !ra || !rb) { st.textContent = 'Pick two runs, A and B.'; st.dataset.state = 'none'; return; }
    const bad = [a.error && `A: ${a.error}`, b.error && `B: ${b.error}`].filter(Boolean);
    if (bad.length) { st.textContent = `No KPIs: ${bad.join('; ')}`; st.dataset.state = 'error'; return; }
    const running = [ra, rb].filter((s) => !s.closed && s.state !== 'finished');
    st.textContent = `KPIs from the core of A over 0 … ${fmt(a.tEnd)} s and of B over 0 … ${fmt(b.tEnd)} s` +
      (running.length ? ` (${running.map((s) => s.label).join(', ')} still running: Update KPIs for later samples)` : '');
    st.dataset.state = 'done';
    const hr = el('tr');
    for (const h of ['KPI', 'unit', `A: ${ra.label}`, `B: ${rb.label}`, 'B − A', 'change']) hr.append(el('th', { scope: 'col', text: h }));
    thead.append(hr);
    for (const r of rows) {
      const tr = el('tr', { 'data-kpi': r.name });
      tr.append(el('th', { scope: 'row', text: r.name }), el('td', { class: 'unit', text: r.unit }));
      for (const [cls, text] of [['a', r.a], ['b', r.b], ['delta', r.delta], ['percent', r.percent]]) {
        const td = el('td', { class: cls, text });
        if (text === 'not evaluated') {
          td.classList.add('not-evaluated');
          const why = r.notEvaluated.find((w) => w.startsWith(cls.toUpperCase()));
          if (why) td.title = why;
        }
        tr.append(td);
      }
      if (r.percentValue !== null) tr.dataset.percent = String(r.percentValue);
      if (r.deltaValue !== null) tr.dataset.delta = String(r.deltaValue);
      tbody.append(tr);
    }
  }

  // One animation frame while Compare is shown.
  function tick(now, drawPlots) {
    if (now - lastCheck > RECHECK_MS) { lastCheck = now; rebuild(false); }
    if (drawPlots) updatePlots();
  }

  // Compare's channels and "Overlay every session" survive a reload (js/layout.js).
  const saved = loadLayout('compare');
  const savedChannels = saved && Array.isArray(saved.channels) ? saved.channels.map((c) => (typeof c === 'string' ? c : '')) : [];
  if (saved && typeof saved.all === 'boolean') $('cmp-all').checked = saved.all;
  const saveChoice = () => saveLayout('compare', { channels: [...document.querySelectorAll('.cmp-ch')].map((x) => x.value), all: $('cmp-all').checked });
  for (const sel of document.querySelectorAll('.cmp-ch')) sel.addEventListener('change', () => { saveChoice(); rebuild(true); });
  $('cmp-all').addEventListener('change', saveChoice);
  for (const id of ['cmp-a', 'cmp-b', 'cmp-all']) $(id).addEventListener('change', () => rebuild(false));
  $('cmp-swap').addEventListener('click', () => {
    const a = $('cmp-a').value;
    $('cmp-a').value = $('cmp-b').value;
    $('cmp-b').value = a;
    rebuild(false);
  });
  $('cmp-kpi-update').addEventListener('click', () => updateKpis());
  return { rebuild, tick };
}
