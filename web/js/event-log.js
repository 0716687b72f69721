// The event log beside the live plots: the server's events, the page's own control
// and TVD switches, manoeuvre phases and the saturation the page can see itself;
// each event may also put a marker on the session's plots.

import { $, el } from './dom.js';

const KIND_MARK = { control: '#1f5fbf', error: '#b3261e', saturation: '#a05a00', phase: '#5a3bb5', finished: '#2b8a3e' };
const MAX_LINES = 300;

export function initEventLog(app) {
  let lastInputEvent = null;

  function log(s, ev) {
    const kind = ev.kind || 'other';
    const entry = { t: ev.t || 0, kind, text: ev.text || '', session: s, marker: ev.marker !== undefined ? ev.marker : KIND_MARK[kind] };
    // Slider drags send many inputs: fold repeats of one input into one line.
    if (kind === 'input' && lastInputEvent && lastInputEvent.session === s) {
      const a = /^(\S+) =/.exec(entry.text), b = /^(\S+) =/.exec(lastInputEvent.text);
      if (a && b && a[1] === b[1] && entry.t - lastInputEvent.t < 2 && s.events[s.events.length - 1] === lastInputEvent) {
        lastInputEvent.text = entry.text;
        lastInputEvent.t = entry.t;
        if (lastInputEvent.li) {
          lastInputEvent.li.querySelector('.t').textContent = entry.t.toFixed(2);
          lastInputEvent.li.querySelector('.text').textContent = entry.text;
        }
        return;
      }
    }
    s.addEvent(entry);
    if (kind === 'input') lastInputEvent = entry;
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
  $('ev-clear').addEventListener('click', () => { for (const s of app.sessions.values()) s.events = []; render(); });
  return { log, render, checkSaturation };
}
