// Batch sweeps over REST (docs/rest.md): POST /api/v1/batches with a base scenario
// and a grid of one or two JSON pointers, poll its progress, show the KPI table
// (filled in as runs finish), plot a KPI over the swept parameter, offer the CSV.

import { fmt, unitScale, onUnitSystem } from './units.js';
import { PALETTE } from './plots.js';
import { addExportButtons, uplotFigure, svgElementFigure } from './plotexport.js';

const $ = (id) => document.getElementById(id);
const POLL_MS = 400;

// "0.4, 0.7, 1" or "0.4:0.3:1.0" -> numbers; other words stay strings (enums).
export function parseValues(text) {
  const s = text.trim();
  if (!s) return [];
  const range = /^(-?[\d.eE+-]+)\s*:\s*(-?[\d.eE+-]+)\s*:\s*(-?[\d.eE+-]+)$/.exec(s);
  if (range) {
    const [a, step, b] = range.slice(1).map(Number);
    if (!(step > 0) || !Number.isFinite(a) || !Number.isFinite(b)) throw new Error('a range needs start:step:end with step > 0');
    const out = [];
    for (let k = 0; a + k * step <= b + step * 1e-9 && k < 10000; k++) out.push(Math.round((a + k * step) * 1e9) / 1e9);
    return out;
  }
  return s.split(/[,;\s]+/).filter(Boolean).map((w) => (Number.isFinite(Number(w)) ? Number(w) : w));
}

// A designed sweep's parameter from its text: "10..30" (a range), "600..2400 log"
// (a range on a log scale) or a list of values as parseValues reads it.
export function parseDesignParam(text) {
  const s = text.trim();
  const range = /^(-?[\d.eE+-]+)\s*\.\.\s*(-?[\d.eE+-]+)(\s+log)?$/.exec(s);
  if (range) {
    const min = Number(range[1]), max = Number(range[2]);
    if (!Number.isFinite(min) || !Number.isFinite(max) || !(max > min)) throw new Error('a range needs min..max with max > min');
    return range[3] ? { min, max, scale: 'log' } : { min, max };
  }
  const values = parseValues(s);
  if (!values.length) throw new Error('give a range min..max, or values');
  return { values };
}

// Pass/fail KPIs and the KPIs they are decided from (docs/kpi.md): when one of
// those could not be computed, the verdict was not reached either, even where the
// core reports false (an older core) rather than "not evaluated".
const KPI_PREREQUISITES = {
  swd_stability_pass: ['swd_yaw_rate_ratio_1s', 'swd_yaw_rate_ratio_1_75s'],
  swd_responsiveness_pass: ['swd_lateral_displacement'],
  swd_pass: ['swd_yaw_rate_ratio_1s', 'swd_yaw_rate_ratio_1_75s', 'swd_lateral_displacement'],
};

// Why a KPI of a run's KPI object could not be computed, or null when it was.
// The core writes such a KPI as {"value": null, "not_evaluated": "why"}, or (older)
// as a null value or not at all.
export function kpiNotEvaluated(kpis, name, seen = new Set()) {
  const v = kpis ? kpis[name] : undefined;
  if (v && typeof v === 'object' && typeof v.not_evaluated === 'string') return v.not_evaluated || 'not evaluated';
  if (v === undefined || v === null) return 'the core did not compute it for this run';
  if (typeof v === 'object' && (v.value === null || v.value === undefined)) return 'the core could not compute it from this run';
  seen.add(name);
  for (const dep of KPI_PREREQUISITES[name] || []) {
    if (seen.has(dep) || !kpis || !(dep in kpis)) continue;
    const why = kpiNotEvaluated(kpis, dep, seen);
    if (why) return `${dep} not evaluated: ${why}`;
  }
  return null;
}

// A KPI cell: {text, title, state: 'value' | 'pass' | 'fail' | 'not-evaluated'};
// numbers in the page's unit choice (units.js), verdicts as pass/fail.
export function kpiCell(kpis, name) {
  const why = kpiNotEvaluated(kpis, name);
  if (why) return { text: 'not evaluated', title: why, state: 'not-evaluated' };
  const v = kpis[name];
  const value = v && typeof v === 'object' ? v.value : v;
  if (typeof value === 'boolean') return { text: value ? 'pass' : 'fail', title: '', state: value ? 'pass' : 'fail' };
  if (typeof value !== 'number') return { text: String(value), title: '', state: 'value' };
  const u = unitScale(v && v.unit, name);
  return { text: fmt(value * u.k), title: '', state: 'value' };
}

// The value a KPI contributes to a plot (display units), or null.
export function kpiPlotValue(kpis, name) {
  if (kpiNotEvaluated(kpis, name)) return null;
  const v = kpis[name];
  const value = v && typeof v === 'object' ? v.value : v;
  if (typeof value === 'boolean') return value ? 1 : 0;
  return typeof value === 'number' ? value * unitScale(v && v.unit, name).k : null;
}

// Whether a JSON pointer names an existing member of a document.
export function hasPointer(doc, ptr) {
  let o = doc;
  for (const k of ptr.replace(/^\//, '').split('/').map((x) => x.replace(/~1/g, '/').replace(/~0/g, '~'))) {
    if (o === null || typeof o !== 'object' || !(k in o)) return false;
    o = o[k];
  }
  return true;
}

export function initBatch(app, src) {
  src.baseHas = hasPointer;
  const state = { id: null, timer: null, results: null, lastDone: -1, total: 0 };
  app.batch = state;
  const form = $('batch-form');
  const err = $('batch-error');

  const clear = () => {
    err.hidden = true;
    err.textContent = '';
    for (const e of form.querySelectorAll('.field-error.dyn')) e.remove();
    for (const e of form.querySelectorAll('[aria-invalid=true]')) e.removeAttribute('aria-invalid');
  };
  const fieldError = (input, message) => {
    input.setAttribute('aria-invalid', 'true');
    const p = document.createElement('p');
    p.className = 'field-error dyn';
    p.setAttribute('role', 'alert');
    p.id = `${input.id}-err`;
    p.textContent = message;
    input.setAttribute('aria-describedby', p.id);
    input.insertAdjacentElement('afterend', p);
  };

  async function baseDoc() {
    const which = $('batch-base').value;
    if (which === 'view') {
      const v = await src.viewScenario();
      if (!v.doc) throw new Error(v.why);
      return v.doc;
    }
    if (which === 'builder') return src.builderDoc();
    if (which === 'json') {
      try { return JSON.parse(src.editorText()); } catch (e) { throw new Error(`the JSON editor's scenario is not valid JSON: ${e.message}`, { cause: e }); }
    }
    const doc = await src.bundledDoc();
    if (!doc) throw new Error(`the server cannot send the bundled scenario "${src.bundledName()}" (GET /api/v1/scenarios/{name}); use the builder or the JSON editor as the base`);
    return doc;
  }

  // What the base is and how long its runs last (the duration field's default).
  async function describeBase() {
    const box = $('batch-base-desc');
    let doc = null, label;
    try {
      const which = $('batch-base').value;
      if (which === 'view') { const v = await src.viewScenario(); doc = v.doc; label = v.doc ? v.label : v.why; } else {
        doc = await baseDoc();
        label = which === 'bundled' ? src.bundledName() : (doc && doc.name) || which;
      }
    } catch (x) { label = x.message; }
    const dur = doc && typeof doc.duration === 'number' ? doc.duration : null;
    box.textContent = doc ? `Base: ${label}; its own duration ${dur === null ? 'is not set' : `${fmt(dur)} s`}${$('batch-duration').value.trim() ? ', overridden below' : ' (used when the duration is empty)'}.` : `Base: ${label}`;
    box.dataset.duration = dur === null ? '' : String(dur);
    box.dataset.base = doc ? label : '';
  }
  $('batch-base').addEventListener('change', describeBase);
  $('batch-duration').addEventListener('input', describeBase);
  state.describeBase = describeBase;

  form.addEventListener('submit', async (e) => {
    e.preventDefault();
    clear();
    let base;
    try { base = JSON.parse(JSON.stringify(await baseDoc())); } catch (x) { err.textContent = x.message; err.hidden = false; return; }
    const dur = $('batch-duration').value.trim();
    if (dur) base.duration = Number.isFinite(Number(dur)) ? Number(dur) : dur;
    const grid = {};
    const axes = [];
    const type = $('batch-design').value;
    const parameters = [];
    for (const k of ['p1', 'p2']) {
      const path = $(`${k}-path`).value.trim();
      const vt = $(`${k}-values`).value;
      if (!path && !vt.trim()) continue;
      if (!path) { fieldError($(`${k}-path`), 'give a JSON pointer, like /road/mu'); return; }
      if (type !== 'grid') {
        try { parameters.push({ path, ...parseDesignParam(vt) }); } catch (x) { fieldError($(`${k}-values`), x.message); return; }
        axes.push({ key: k, path });
        continue;
      }
      let vals;
      try { vals = parseValues(vt); } catch (x) { fieldError($(`${k}-values`), x.message); return; }
      if (!vals.length) { fieldError($(`${k}-values`), 'give at least one value'); return; }
      grid[path] = vals;
      axes.push({ key: k, path });
    }
    if (!axes.length) { fieldError($('p1-path'), 'a sweep needs at least one parameter'); return; }
    const sweep = { base };
    if (type === 'grid') sweep.grid = grid;
    else {
      sweep.design = { type, samples: Number($('batch-samples').value), parameters };
      if (type !== 'sobol') sweep.design.seed = Number($('batch-seed').value);
    }
    const body = { name: $('batch-name').value || 'sweep', sweep };
    const r = await fetch('/api/v1/batches', { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(body) });
    const j = await r.json().catch(() => null);
    if (r.status !== 202) {
      const e2 = (j && j.error) || { message: `HTTP ${r.status}`, path: '' };
      // Point at the parameter that failed: its values (/sweep/grid/<key>/<i>), its
      // pointer (/sweep/grid/<key>, or a field of the base the pointer creates),
      // else say where in the base.
      const esc = (p) => p.replace(/~/g, '~0').replace(/\//g, '~1');
      const ep = e2.path || '';
      // "…/0: run 0: /road/muu: unknown field 'muu'": the pointer, not the value, is wrong.
      const inner = /run \d+: (\/\S*): (.*)$/.exec(e2.message || '');
      const badKey = (a) => inner && inner[1] === a.path && /unknown field/.test(inner[2]);
      const valuesOf = axes.find((a) => ep.startsWith(`/sweep/grid/${esc(a.path)}/`) && !badKey(a));
      const keyOf = axes.find((a) => ep === `/sweep/grid/${esc(a.path)}` || (ep.startsWith(`/sweep/grid/${esc(a.path)}/`) && badKey(a)) ||
        (ep.startsWith('/sweep/base/') && a.path.startsWith(ep.slice('/sweep/base'.length)) &&
         !(src.baseHas && src.baseHas(base, ep.slice('/sweep/base'.length)))));
      // A designed sweep: /sweep/design/parameters/<i>/... is that parameter's field.
      const dm = /^\/sweep\/design\/parameters\/(\d+)(\/path)?/.exec(ep);
      if (dm && axes[Number(dm[1])]) { fieldError($(`${axes[Number(dm[1])].key}-${dm[2] ? 'path' : 'values'}`), e2.message); return; }
      if (/^\/sweep\/design\/samples/.test(ep)) { fieldError($('batch-samples'), e2.message); return; }
      if (/^\/sweep\/design\/seed/.test(ep)) { fieldError($('batch-seed'), e2.message); return; }
      if (valuesOf) fieldError($(`${valuesOf.key}-values`), e2.message);
      else if (keyOf) fieldError($(`${keyOf.key}-path`), e2.message);
      else if (ep === '/sweep/base/duration') fieldError($('batch-duration'), e2.message);
      else { err.textContent = e2.message; err.dataset.path = ep; err.hidden = false; }
      return;
    }
    state.id = j.id;
    state.axes = axes;
    state.design = type;
    state.name = body.name;
    state.total = j.total;
    state.lastDone = -1;
    state.results = null;
    $('batch-csv').hidden = true;
    $('batch-cancel').disabled = false;
    renderTable(null);
    poll();
  });

  $('batch-cancel').addEventListener('click', async () => {
    if (!state.id) return;
    await fetch(`/api/v1/batches/${state.id}`, { method: 'DELETE' });
  });
  $('kpi-select').addEventListener('change', () => { renderKpiPlot(); renderSensitivity(); });
  const showDesign = () => {
    const designed = $('batch-design').value !== 'grid';
    for (const id of ['batch-samples', 'batch-seed']) {
      $(id).disabled = !designed || (id === 'batch-seed' && $('batch-design').value === 'sobol');
    }
    $('values-help').dataset.mode = designed ? 'design' : 'grid';
  };
  $('batch-design').addEventListener('change', showDesign);
  showDesign();
  // The unit choice changed: the table and the plot again, in the new units.
  onUnitSystem(() => { if (state.results) { renderTable(state.results); renderKpiPlot(); } });

  async function poll() {
    clearTimeout(state.timer);
    const id = state.id;
    const r = await fetch(`/api/v1/batches/${id}`);
    if (id !== state.id) return;
    const st = await r.json();
    const done = st.done;
    const terminal = !['queued', 'running'].includes(st.state);
    // The results first, then the state: "done" is shown once the table has every run.
    if (done !== state.lastDone && (terminal || st.total <= 400)) {
      state.lastDone = done;
      await loadResults(id);
      if (id !== state.id) return;
    }
    $('batch-progress').value = st.progress || 0;
    $('batch-state').textContent = `${st.state}: ${done} of ${st.total} runs finished${st.failed ? `, ${st.failed} failed` : ''}${st.running ? `, ${st.running} running` : ''}${st.cancelled ? `, ${st.cancelled} cancelled` : ''}`;
    $('batch-state').dataset.state = st.state;
    if (terminal) {
      $('batch-cancel').disabled = true;
      const a = $('batch-csv');
      a.href = `/api/v1/batches/${id}/results?format=csv`;
      a.download = `${(state.name || 'sweep').replace(/[^\w.-]+/g, '_')}.csv`;
      a.hidden = false;
      return;
    }
    state.timer = setTimeout(poll, POLL_MS);
  }

  async function loadResults(id) {
    const r = await fetch(`/api/v1/batches/${id}/results`);
    if (!r.ok || id !== state.id) return;
    state.results = await r.json();
    renderTable(state.results);
    renderKpiPlot();
    if (['done', 'cancelled'].includes(state.results.state)) renderSensitivity();
  }

  // Each parameter's first-order effect on the chosen KPI (GET .../sensitivity),
  // as horizontal bars: the share of the KPI's variance it explains alone.
  async function renderSensitivity() {
    const box = $('sens-plot');
    box.textContent = '';
    delete box.dataset.bars;
    const k = $('kpi-select').value;
    if (!state.id || !k || state.design === 'grid' || !state.design) return;
    const id = state.id;
    const r = await fetch(`/api/v1/batches/${id}/sensitivity?kpi=${encodeURIComponent(k)}`);
    const j = await r.json().catch(() => null);
    if (id !== state.id || k !== $('kpi-select').value) return;
    const h = document.createElement('h3');
    h.textContent = `Sensitivity of ${k} (first order)`;
    box.append(h);
    if (!r.ok) {
      const p = document.createElement('p');
      p.className = 'muted small';
      p.textContent = (j && j.error && j.error.message) || `HTTP ${r.status}`;
      box.append(p);
      return;
    }
    const NS = 'http://www.w3.org/2000/svg';
    const rowH = 26, left = 200, width = 480;
    const svg = document.createElementNS(NS, 'svg');
    svg.setAttribute('viewBox', `0 0 ${left + width + 60} ${rowH * j.parameters.length + 24}`);
    svg.setAttribute('role', 'img');
    svg.setAttribute('aria-label', `first-order sensitivity of ${k}`);
    j.parameters.forEach((p, i) => {
      const s = p.first_order == null ? 0 : Math.max(0, Math.min(1, p.first_order));
      const y = 4 + i * rowH;
      const label = document.createElementNS(NS, 'text');
      label.setAttribute('x', left - 8); label.setAttribute('y', y + 16); label.setAttribute('text-anchor', 'end');
      label.textContent = p.path;
      const bar = document.createElementNS(NS, 'rect');
      bar.setAttribute('x', left); bar.setAttribute('y', y); bar.setAttribute('height', rowH - 8);
      bar.setAttribute('width', Math.max(1, s * width)); bar.setAttribute('fill', PALETTE[i % PALETTE.length]);
      bar.dataset.path = p.path;
      bar.dataset.value = String(p.first_order);
      const val = document.createElementNS(NS, 'text');
      val.setAttribute('x', left + s * width + 6); val.setAttribute('y', y + 16);
      val.textContent = p.first_order == null ? 'n/a' : p.first_order.toFixed(2);
      svg.append(label, bar, val);
    });
    box.append(svg);
    addExportButtons(box, { name: `${state.name || 'sweep'} sensitivity ${k}`, title: h.textContent, getSVG: () => svgElementFigure(svg, h.textContent) });
    const note = document.createElement('p');
    note.className = 'muted small';
    note.textContent = `${j.runs} runs; ${j.reference}`;
    box.append(note);
    box.dataset.bars = String(j.parameters.length);
  }

  function kpiNames(res) {
    const names = new Map();
    for (const row of res.results) if (row.kpis) for (const [k, v] of Object.entries(row.kpis)) if (!names.has(k) || (!names.get(k) && v && v.unit)) names.set(k, v && v.unit);
    return names;
  }

  function renderTable(res) {
    const thead = document.querySelector('#kpi-table thead');
    const tbody = document.querySelector('#kpi-table tbody');
    thead.textContent = '';
    tbody.textContent = '';
    if (!res) return;
    const params = state.axes.map((a) => a.path);
    const kpis = kpiNames(res);
    const hr = document.createElement('tr');
    const th = (text, unit) => {
      const c = document.createElement('th');
      c.scope = 'col';
      c.textContent = text;
      if (unit) { const u = document.createElement('span'); u.className = 'u'; u.textContent = ` [${unit}]`; c.append(u); }
      hr.append(c);
    };
    th('#'); th('status');
    for (const p of params) th(p);
    for (const [k, u] of kpis) th(k, u ? unitScale(u, k).unit : '');
    th('error');
    thead.append(hr);
    const rows = res.results.slice().sort((a, b) => a.index - b.index);
    for (const row of rows) {
      const tr = document.createElement('tr');
      tr.dataset.index = String(row.index);
      const td = (text, cls) => { const c = document.createElement('td'); c.textContent = text; if (cls) c.className = cls; tr.append(c); };
      td(String(row.index));
      td(row.status, `status ${row.status}`);
      for (const p of params) td(row.params && row.params[p] !== undefined ? String(row.params[p]) : '');
      for (const [k] of kpis) {
        if (!row.kpis) { td(''); continue; }
        const c = kpiCell(row.kpis, k);
        td(c.text, `kpi ${c.state}`);
        const cell = tr.lastElementChild;
        cell.dataset.kpi = k;
        if (c.title) cell.title = c.title;
      }
      td(row.error || '', row.error ? 'failed' : '');
      tbody.append(tr);
    }
    const sel = $('kpi-select');
    const keep = sel.value;
    sel.textContent = '';
    for (const [k, u] of kpis) { const o = document.createElement('option'); o.value = k; o.textContent = `${k}${u ? ` (${unitScale(u, k).unit})` : ''}`; sel.append(o); }
    sel.value = kpis.has(keep) ? keep : kpis.has('max_yaw_rate') ? 'max_yaw_rate' : sel.options[0] ? sel.options[0].value : '';
  }

  function renderKpiPlot() {
    const box = $('kpi-plot');
    const res = state.results;
    const k = $('kpi-select').value;
    if (state.plot) { state.plot.destroy(); state.plot = null; }
    box.textContent = '';
    if (!res || !k || !state.axes.length) return;
    const p1 = state.axes[0].path, p2 = state.axes[1] && state.axes[1].path;
    const xs = [...new Set(res.results.map((r) => r.params && r.params[p1]).filter((v) => typeof v === 'number'))].sort((a, b) => a - b);
    if (!xs.length) { box.textContent = `${p1} is not numeric: see the table`; return; }
    // A grid groups its runs by the second parameter; a sampled design has as many
    // values as runs, so its runs are one scatter series over the first parameter.
    const grouped = p2 && (!state.design || state.design === 'grid');
    const groups = grouped ? [...new Set(res.results.map((r) => r.params && r.params[p2]))] : [undefined];
    const unit = (res.results.find((r) => r.kpis && r.kpis[k]) || { kpis: { [k]: {} } }).kpis[k].unit;
    const data = [xs, ...groups.map((g) => xs.map((x) => {
      const row = res.results.find((r) => r.params && r.params[p1] === x && (!grouped || r.params[p2] === g));
      return row && row.kpis ? kpiPlotValue(row.kpis, k) : null;
    }))];
    const h = document.createElement('h3');
    h.textContent = `${k} over ${p1}`;
    box.append(h);
    const holder = document.createElement('div');
    box.append(holder);
    const width = Math.max(300, box.clientWidth - 16);
    const shown = unit ? unitScale(unit, k).unit : '';
    const kpiName = shown ? `${k} (${shown})` : k;
    state.plot = new uPlot({
      width, height: 260,
      // A key, not a read-out: a live legend shows "--" for every series until the
      // cursor is over a run; each series names the KPI, its unit and its group.
      legend: { live: false },
      scales: { x: { time: false } },
      axes: [{ label: p1, labelSize: 16 }, { label: shown || k, labelSize: 16, size: 60 }],
      series: [{ label: p1 }, ...groups.map((g, i) => ({
        label: grouped ? `${kpiName}, ${p2} = ${g}` : kpiName, stroke: grouped ? PALETTE[i % PALETTE.length] : null, width: grouped ? 2 : 0,
        points: { show: true, size: 7, fill: PALETTE[i % PALETTE.length] }, spanGaps: true,
      }))],
    }, data, holder);
    addExportButtons(box, { name: `${state.name || 'sweep'} ${k}`, title: h.textContent, getSVG: () => uplotFigure(state.plot, h.textContent) });
    box.dataset.series = String(groups.length);
    box.dataset.points = String(xs.length);
  }

  return { describeBase };
}
