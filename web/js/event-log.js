// The event log beside the live plots: the server's events, the page's own control
// and TVD switches, manoeuvre phases and the saturation the page can see itself;
// each event may also put a marker on the session's plots.

import { $, el } from './dom.js';

const KIND_MARK = { control: '#1f5fbf', error: '#b3261e', saturation: '#a05a00', phase: '#5a3bb5', finished: '#2b8a3e' };
const MAX_LINES = 300;
// Changes of one input less than this apart (sim time, s) are one burst: one log
// line and one plot marker (at the burst's start), however many key presses or
// slider steps it took.
export const COALESCE_S = 2;

// Folds an input event into the session's running burst of that input, if any:
// returns the burst's entry (updated) or null when it starts a new one.
// bursts: Map input name -> entry, per session.
export function foldInput(bursts, entry) {
  const m = /^(\S+) = (.*)$/.exec(entry.text);
  if (!m) return null;
  const prev = bursts.get(m[1]);
  if (prev && entry.t >= prev.t && entry.t - prev.tLast < COALESCE_S) {
    prev.count++;
    prev.tLast = entry.t;
    prev.last = m[2];
    prev.text = `${m[1]} = ${m[2]} (${prev.count} changes, ${prev.t.toFixed(2)}–${entry.t.toFixed(2)} s)`;
    return prev;
  }
  entry.count = 1;
  entry.tLast = entry.t;
  bursts.set(m[1], entry);
  return null;
}

export function initEventLog(app) {
  const bursts = new WeakMap(); // session -> Map(input -> its burst's entry)

  function log(s, ev) {
    const kind = ev.kind || 'other';
    const entry = { t: ev.t || 0, kind, text: ev.text || '', session: s, marker: ev.marker !== undefined ? ev.marker : KIND_MARK[kind] };
    // Key presses and slider drags send many inputs: one line (and one marker) a burst.
    if (kind === 'input') {
      if (!bursts.has(s)) bursts.set(s, new Map());
      const b = bursts.get(s);
      const prev = foldInput(b, entry);
      if (prev && s.events.includes(prev)) {
        if (prev.li) prev.li.querySelector('.text').textContent = prev.text;
        return;
      }
      if (prev) { b.delete(/^(\S+) =/.exec(entry.text)[1]); foldInput(b, entry); }
    }
    s.addEvent(entry);
    if (app.focus === s || $('drive-all').checked) appendLi(entry);
  }

  function visible(kind) {
    const f = $('ev-filter').value;
    if (f === 'important') return ['phase', 'saturation', 'error', 'finished', 'session'].includes(kind);
    if (f === 'control') return ['control', 'input'].includes(kind);
    return true;
  }

  function appendLi(entry) {
    if (!visible(entry.kind)) return;
    const ol = $('event-log');
    const li = el('li', { class: `ev-${entry.kind}`, 'data-kind': entry.kind, 'data-session': entry.session.id },
      el('span', { class: 't', text: entry.t.toFixed(2) }),
      el('span', { class: 'kind' }, el('span', { class: 'who', style: `background:${entry.session.color}`, title: entry.session.label }), entry.kind),
      el('span', { class: 'text', text: entry.text }));
    entry.li = li;
    ol.prepend(li);
    while (ol.childElementCount > MAX_LINES) ol.lastElementChild.remove();
  }

  function render() {
    const ol = $('event-log');
    ol.textContent = '';
    const all = $('drive-all').checked;
    const evs = [];
    for (const s of app.sessions.values()) if (all || s === app.focus) evs.push(...s.events);
    evs.sort((a, b) => a.t - b.t);
    for (const e of evs.slice(-MAX_LINES)) appendLi(e);
  }

  // Saturation the page can see itself (steering at max_steer, a drive motor at its
  // torque limit), besides the core's saturation events.
  function checkSaturation(s) {
    const st = s.store;
    const flag = (key, on, text) => {
      if (on && !s.sat[key]) { s.sat[key] = true; log(s, { t: s.now(), kind: 'saturation', text: `${text} (dashboard)` }); }
      else if (!on && s.sat[key]) { s.sat[key] = false; log(s, { t: s.now(), kind: 'saturation', text: `${key} back within its limit (dashboard)`, marker: null }); }
    };
    const steer = st.last('steer');
    if (steer !== undefined && s.limits.max_steer) flag('steer', Math.abs(steer) >= s.limits.max_steer * 0.999, `steering at its limit ${(s.limits.max_steer * 180 / Math.PI).toFixed(1)} deg`);
    if (s.limits.motor_max) {
      for (const name of st.channels) {
        if (!/^motor_/.test(name)) continue;
        const v = st.last(name);
        if (v !== undefined) flag(name, Math.abs(v) >= s.limits.motor_max * 0.995, `${name} at its torque limit ${s.limits.motor_max} N·m`);
      }
    }
  }

  $('drive-all').addEventListener('change', render);
  $('ev-filter').addEventListener('change', render);
  $('ev-clear').addEventListener('click', () => { for (const s of app.sessions.values()) { s.events = []; bursts.delete(s); } render(); });
  return { log, render, checkSaturation };
}
