// The Live view's downloads of the focused session: its traces as CSV (a units
// row, round-trip numbers) or as a MAT-file, and its scenario with the controls
// applied here as input tables, which `tvsim run` replays (docs/outputs.md).

import { $ } from './dom.js';
import { saveFile } from './plotexport.js';
import { matFile } from './matfile.js';
import { mergePatch, replayScenario } from './replay.js';

// The samples the page holds (the subscribed channels over the rolling window).
export function traceColumns(s) {
  const cols = {};
  for (const name of s.subscribed || []) cols[name] = s.store.col(name);
  return cols;
}

export function traceCSV(s) {
  const names = s.subscribed || [];
  const cols = names.map((n) => s.store.col(n));
  const cell = (v) => (/[",\n]/.test(v) ? `"${v.replace(/"/g, '""')}"` : v);
  const lines = [names.map(cell).join(','), names.map((n) => cell(s.unit(n))).join(',')];
  const rows = cols.length ? cols[0].length : 0;
  for (let r = 0; r < rows; r++) lines.push(cols.map((c) => (Number.isFinite(c[r]) ? String(c[r]) : '')).join(','));
  return lines.join('\n') + '\n';
}

// The scenario document the session was created from.
export async function sessionDoc(s, fetchJSON) {
  let doc = s.doc;
  if (!doc && s.request && s.request.kind === 'preset') {
    doc = await fetchJSON(`/api/v1/scenarios/${encodeURIComponent(s.request.preset)}`);
    if (s.request.overrides) doc = mergePatch(doc, s.request.overrides);
  }
  doc = JSON.parse(JSON.stringify(doc || {}));
  if (Number.isFinite(s.duration)) doc.duration = s.duration;
  return doc;
}

export async function replayDoc(s, fetchJSON) {
  return replayScenario(await sessionDoc(s, fetchJSON), s.inputInfo, s.controls || []);
}

export function initDownloads(app) {
  const fetchJSON = async (url) => {
    const r = await fetch(url);
    if (!r.ok) throw new Error(`${url}: ${r.status}`);
    return r.json();
  };
  const base = (s) => (s.label || 'session').replace(/[^\w.-]+/g, '_');
  const focus = () => (app.focus && app.focus.store ? app.focus : null);
  $('dl-csv').addEventListener('click', () => {
    const s = focus();
    if (s) saveFile(`${base(s)}.csv`, 'text/csv', traceCSV(s));
  });
  $('dl-mat').addEventListener('click', async () => {
    const s = focus();
    if (!s) return;
    const doc = await replayDoc(s, fetchJSON);
    const units = Object.fromEntries(s.channels.map((c) => [c.name, c.unit]));
    saveFile(`${base(s)}.mat`, 'application/x-matlab-data', matFile(traceColumns(s), units, JSON.stringify(doc, null, 1)));
  });
  $('dl-scenario').addEventListener('click', async () => {
    const s = focus();
    if (!s) return;
    const doc = await replayDoc(s, fetchJSON);
    saveFile(`${base(s)}_replay.json`, 'application/json', JSON.stringify(doc, null, 1) + '\n');
  });
}
