// The Compare view: four plots, each one channel of every session overlaid, with
// a legend; sessions started or closed meanwhile join or leave the plots.

import { $, el } from './dom.js';
import { Plot, FRAME_BUDGET_MS, sliceSession, mergeSessions, unitsFor } from './plots.js';
import { displayUnit } from './units.js';

const DEFAULT_CHANNELS = ['yaw_rate', 'beta', 'yaw_moment', 'torque_rr'];
const RECHECK_MS = 500;

export function initCompare(app) {
  let sig = '';     // the sessions and channels the plots were built for
  let rr = 0;       // round-robin start among the plots
  let lastCheck = 0;

  function channels() {
    const names = new Map();
    for (const s of app.sessions.values()) for (const c of s.channels) if (c.name !== 't' && s.subscribed.includes(c.name)) names.set(c.name, c.unit);
    return names;
  }

  function rebuild(force) {
    const names = channels();
    const now = [...app.sessions.values()].map((s) => `${s.id}:${s.label}`).join('|') + '#' + [...names.keys()].join(',');
    const sels = [...document.querySelectorAll('.cmp-ch')];
    if (now !== sig) {
      sels.forEach((sel, i) => {
        const keep = sel.value;
        sel.textContent = '';
        for (const [n, u] of names) sel.append(el('option', { value: n, text: `${n} (${displayUnit(n, u).unit})` }));
        sel.value = names.has(keep) ? keep : names.has(DEFAULT_CHANNELS[i]) ? DEFAULT_CHANNELS[i] : (sel.options[i] || sel.options[0] || {}).value || '';
      });
    }
    if (!force && now === sig) return;
    sig = now;
    for (const p of app.cmpPlots) p.destroy();
    app.cmpPlots = [];
    const box = $('compare-plots');
    box.textContent = '';
    const sessions = [...app.sessions.values()];
    if (!sessions.length) { box.append(el('p', { class: 'muted', text: 'No sessions to compare yet.' })); return; }
    sels.forEach((sel, i) => {
      const ch = sel.value;
      if (!ch) return;
      const unit = displayUnit(ch, names.get(ch)).unit;
      const p = new Plot(box, { id: `cmp${i + 1}`, title: `${ch}: every session`, view: app.cmpView, syncKey: 'cmp', height: 230 });
      p.channel = ch;
      p.ensure(sessions.map((s) => ({ label: s.label, color: s.color, unit, axis: 'y' })));
      p.sessions = sessions;
      app.cmpPlots.push(p);
    });
  }

  function updatePlots() {
    const sessions = [...app.sessions.values()].filter((s) => s.store && s.store.length);
    if (!sessions.length || !app.cmpPlots.length) return;
    let tmin = Infinity, tmax = -Infinity;
    for (const s of sessions) {
      const t = s.store.col('t');
      tmin = Math.min(tmin, t[0]);
      tmax = Math.max(tmax, t[t.length - 1]);
    }
    const range = app.cmpView.range(tmin, tmax, Math.max(...sessions.map((s) => s.duration || 0)));
    const key = sessions.map((s) => s.store.version).join(',') + `|${app.cmpView.version}|${range}`;
    const t0 = performance.now();
    const plots = app.cmpPlots;
    for (let k = 0; k < plots.length; k++) {
      const p = plots[(rr + k) % plots.length];
      if (!p.stale(key)) continue;
      if (performance.now() - t0 > FRAME_BUDGET_MS) { rr = (rr + k) % plots.length; break; }
      const parts = p.sessions.map((s) => {
        if (!s.store || !s.store.has(p.channel)) return { x: [], y: [] };
        const u = unitsFor(s, [p.channel]);
        const { x, ys } = sliceSession(s.store, [p.channel], range, u);
        return { x, y: ys[0] };
      });
      const m = mergeSessions(parts);
      const total = p.sessions.reduce((a, s) => a + (s.store ? s.store.total : 0), 0);
      p.set([m.x, ...m.ys], range, key, total);
    }
  }

  // One animation frame while Compare is shown.
  function tick(now, drawPlots) {
    if (now - lastCheck > RECHECK_MS) { lastCheck = now; rebuild(false); }
    if (drawPlots) updatePlots();
  }

  for (const sel of document.querySelectorAll('.cmp-ch')) sel.addEventListener('change', () => rebuild(true));
  return { rebuild, tick };
}
