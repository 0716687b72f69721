// The session bar (the sessions this page started, the one in focus) and the
// sessions' lifetime: create with subscribe, focus, close.

import { $, el } from './dom.js';
import { Session } from './sessions.js';
import { docMechanism, docVehicle, initialInputs, tvdStateFromDoc, vehicleGeometry } from './scenario.js';

// deps: log(session, event), onFocus() after the focus changed, onRemoved() after
// a session left the page.
export function initSessionBar(app, deps) {
  function render() {
    const ul = $('session-list');
    ul.textContent = '';
    $('no-sessions').hidden = app.sessions.size > 0;
    for (const s of app.sessions.values()) {
      const li = el('li', { class: 'sess-chip', 'aria-current': String(app.focus === s), 'data-session': s.id });
      li.append(
        el('span', { class: 'swatch', style: `background:${s.color}`, 'aria-hidden': 'true' }),
        el('button', { type: 'button', 'aria-pressed': String(app.focus === s), title: `Show ${s.label} in Live`, onclick: () => setFocus(s), text: s.label }),
        el('span', { class: 'state', text: s.closed ? 'closed' : s.state }),
        el('button', { type: 'button', 'aria-label': `${s.closed ? 'Remove' : 'Close'} session ${s.label}`, title: s.closed ? 'Remove' : 'Close', onclick: () => close(s), text: '×' }),
      );
      ul.append(li);
    }
    const f = app.focus;
    $('drive-target').textContent = f ? `— ${f.label}` : '— no session';
    $('btn-pause').textContent = f && f.state === 'paused' ? 'Resume' : 'Pause';
    for (const id of ['btn-pause', 'btn-reset', 'btn-close', 'speed-factor']) $(id).disabled = !f || f.closed;
  }

  function setFocus(s) {
    app.focus = s || null;
    render();
    deps.onFocus();
  }

  function uniqueLabel(base) {
    const taken = new Set([...app.sessions.values()].map((s) => s.label));
    if (!taken.has(base)) return base;
    for (let i = 2; ; i++) if (!taken.has(`${base} (${i})`)) return `${base} (${i})`;
  }

  // Creates a session from a Start request ({kind: 'scenario', doc} or
  // {kind: 'preset', preset, overrides}) and subscribes to its channels.
  async function create(req, speed) {
    const msg = { type: 'create', speed };
    if (req.kind === 'scenario') msg.scenario = req.doc;
    else { msg.preset = req.preset; if (req.overrides) msg.overrides = req.overrides; }
    const created = await app.conn.request(msg, 'created');
    const vehicle = req.kind === 'scenario' ? docVehicle(req.doc) : req.vehicle;
    const g = vehicleGeometry(app.presets, vehicle);
    const mech = req.kind === 'scenario' ? docMechanism(req.doc) : req.mechanism;
    const s = new Session(created, {
      label: uniqueLabel(req.label), doc: req.doc, request: req, mechanism: mech, vehicle, ...g, phases: req.phases,
      initialInputs: { ...initialInputs(req.doc), ...(req.overrides && req.overrides.actuators ? req.overrides.actuators : {}) },
      tvdOn: req.tvdOn !== undefined ? req.tvdOn : req.kind === 'scenario' ? tvdStateFromDoc(req.doc) : undefined,
    });
    app.sessions.set(s.id, s);
    const channels = s.streamChannels();
    s.startStore(channels);
    const sub = { channels, rate: 50, encoding: 'f32' }; // binary frames: float32 is plenty for plots
    app.conn.owned.set(s.id, { token: s.token, subscribe: sub });
    await app.conn.request({ type: 'subscribe', session: s.id, ...sub }, 'subscribed');
    deps.log(s, { t: 0, kind: 'session', text: `started (${s.inputs.length} inputs, ${s.channels.length} channels, ${s.duration} s)` });
    render();
    return s;
  }

  async function close(s) {
    if (!s.closed) {
      try { await app.conn.request({ type: 'close', session: s.id }, 'closed'); } catch { /* already gone */ }
    }
    app.conn.owned.delete(s.id);
    app.sessions.delete(s.id);
    if (app.focus === s) setFocus([...app.sessions.values()].pop());
    else render();
    deps.onRemoved();
  }

  return { render, setFocus, create, close };
}
