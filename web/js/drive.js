// The Drive panel (left column of Live): sliders for the session's inputs, the
// keyboard on the drive pad, the TVD switch, controller gains, pause/resume/reset/
// close, the speed factor, and "Apply driving to every session".

import { $, el } from './dom.js';
import { DRIVE_INPUTS, RIG_INPUTS, inputMeta } from './inputs.js';
import { initialInputs } from './scenario.js';
import { fmt } from './units.js';

const FLUSH_MS = 40; // at most 25 control messages a second per session

// deps: log(session, event), renderBar(), closeSession(session).
export function initDrive(app, deps) {
  const { log } = deps;
  const pendingSets = new Map();
  let flushTimer = null;

  // A session that reached its duration or closed takes no more driving.
  const ended = (s) => s.closed || s.state === 'finished';

  // The sessions the controls act on: the focused one, or all running ones.
  function targets() {
    if (!app.focus) return [];
    if ($('drive-all').checked) return [...app.sessions.values()].filter((s) => !ended(s));
    return ended(app.focus) ? [] : [app.focus];
  }

  function setInput(name, value, sessions = targets()) {
    for (const s of sessions) {
      if (!s.inputs.includes(name) || ended(s)) continue;
      s.values[name] = value;
      s.touched.add(name);
      if (!pendingSets.has(s)) pendingSets.set(s, {});
      pendingSets.get(s)[name] = value;
    }
    if (pendingSets.size && !flushTimer) flushTimer = setTimeout(flushSets, FLUSH_MS);
  }

  function flushSets() {
    flushTimer = null;
    for (const [s, set] of pendingSets) {
      // The ack's t is when the session applied it: the replay's table step (downloads.js).
      app.conn.request({ type: 'control', session: s.id, set }, 'ack').then((a) => {
        if (Number.isFinite(a.t)) s.controls.push({ t: a.t, set });
      }).catch((e) => {
        log(s, { t: s.now(), kind: 'error', text: e.message });
      });
    }
    pendingSets.clear();
  }

  function controlFor(name, s, container) {
    const info = s.inputInfo && s.inputInfo.find((i) => i.name === name);
    const m = inputMeta(name, info);
    const id = `in-${name.replace(/[^a-z0-9_]/gi, '_')}${container.id === 'generic-inputs' ? '-g' : ''}`;
    // The value set here, else the session's own at its start (created.input_info).
    const cur = s.values[name] !== undefined ? s.values[name] : info && typeof info.value === 'number' ? info.value : undefined;
    const box = el('div', { class: 'ctl', 'data-input': name });
    const label = el('label', { for: id, text: m.label });
    if (m.generic) {
      const inp = el('input', { id, type: 'number', step: 'any', value: cur !== undefined ? String(cur) : '', placeholder: 'as the scenario sets it', 'aria-describedby': `${id}-hint` });
      const go = () => { const v = Number(inp.value); if (inp.value !== '' && Number.isFinite(v)) setInput(name, v); };
      inp.addEventListener('change', go);
      box.append(label, el('span'), inp, el('span', { class: 'hint', id: `${id}-hint`, text: `${name}: SI value, sent on change` }));
      return box;
    }
    const disp = cur !== undefined ? cur * m.k : name === 'mu' ? 1 : 0;
    const out = el('output', { for: id, id: `${id}-out` });
    const inp = el('input', { id, type: 'range', min: String(m.min), max: String(m.max), step: String(m.step), value: String(disp), 'data-input': name });
    const dec = Math.max(0, Math.ceil(-Math.log10(m.step) - 1e-9));
    const show = (known) => {
      const v = Number(inp.value);
      const text = known ? `${m.step === 'any' ? fmt(v) : v.toFixed(dec)} ${m.unit}` : "scenario's";
      out.textContent = text;
      inp.setAttribute('aria-valuetext', known ? text : 'as the scenario sets it');
    };
    inp.addEventListener('input', () => { show(true); setInput(name, Number(inp.value) / m.k); });
    show(cur !== undefined);
    box.append(label, out, inp);
    return box;
  }

  function build() {
    const box = $('drive-controls');
    const gen = $('generic-inputs');
    box.textContent = '';
    gen.textContent = '';
    const s = app.focus;
    if (!s) { box.append(el('p', { class: 'muted small', text: 'Start a session to drive it.' })); return; }
    const rig = !s.channels.some((c) => c.name === 'x');
    for (const name of rig ? RIG_INPUTS : DRIVE_INPUTS) if (s.inputs.includes(name)) box.append(controlFor(name, s, box));
    // TVD on/off, driving whatever on/off input the session lists.
    const t = s.tvd;
    const sw = el('div', { class: 'switch' });
    const btn = el('button', { type: 'button', id: 'tvd-toggle', role: 'switch', 'aria-checked': String(!!s.tvdOn), disabled: !t });
    // "TVD" is the yaw controller when the session has one; otherwise the switch is
    // what it is: a constant open-loop actuator command (the same torque shift
    // whichever way the car turns), and says so.
    const ctrl = t && t.inputs.includes('controller_enable');
    const lbl = el('span', { id: 'tvd-label', text: !t ? 'TVD: this session has no torque-vectoring input' : ctrl ? `TVD: yaw controller (${t.inputs.join(', ')})` : t.kind === 'enable' ? `TVD (${t.inputs.join(', ')})` : `Open-loop TVD command (${t.inputs.join(', ')}), no controller` });
    btn.setAttribute('aria-labelledby', 'tvd-label');
    btn.textContent = s.tvdOn ? 'On' : s.tvdOn === false ? 'Off' : 'Scenario';
    btn.addEventListener('click', () => toggleTvd());
    sw.append(lbl, btn);
    box.append(sw);
    if (t && t.kind !== 'enable') {
      box.append(el('p', { class: 'muted small', id: 'tvd-note', text: 'This session has no yaw controller: "On" applies a fixed command, the same in either turn direction. For closed-loop TVD start it with a Controller (builder) or "TVD on" meaning the yaw-rate controller (Start).' }));
    }
    if (t && t.amountLabel) {
      const id = 'tvd-amount';
      const inp = el('input', { id, type: 'number', min: String(t.min), max: String(t.max), step: String(t.step), value: String(t.on) });
      inp.addEventListener('change', () => {
        const v = Number(inp.value);
        if (!Number.isFinite(v)) return;
        for (const x of targets()) if (x.tvd && x.tvd.kind === t.kind) { x.tvd.on = v; if (x.tvdOn) applyTvd(x, true); }
      });
      box.append(el('div', { class: 'ctl' }, el('label', { for: id, text: t.amountLabel }), el('span'), inp));
    }
    // Controller gains and other live parameters the session lists (by name).
    const gains = s.inputs.filter((n) => /(^|_)(kp|ki|kd|gain)(_|$)/i.test(n));
    const ownSwitch = s.inputs.includes('controller_enable') && !(t && t.inputs.includes('controller_enable'));
    if (gains.length || ownSwitch) {
      box.append(el('h3', { text: 'Controller' }));
      if (ownSwitch) {
        // A TVD switch of its own (tvd_enable) and a controller: a second switch.
        const on = s.values.controller_enable !== 0;
        const cb = el('button', { type: 'button', id: 'ctrl-toggle', role: 'switch', 'aria-checked': String(on), 'aria-labelledby': 'ctrl-label', text: on ? 'On' : 'Off' });
        cb.addEventListener('click', () => {
          const v = cb.getAttribute('aria-checked') === 'true' ? 0 : 1;
          setInput('controller_enable', v);
          for (const x of targets()) log(x, { t: x.now(), kind: 'control', text: `controller ${v ? 'on' : 'off'}` });
          cb.setAttribute('aria-checked', String(!!v));
          cb.textContent = v ? 'On' : 'Off';
        });
        box.append(el('div', { class: 'switch' }, el('span', { id: 'ctrl-label', text: 'Controller (controller_enable)' }), cb));
      }
      for (const g of gains) box.append(controlFor(g, s, box));
    }
    for (const name of s.inputs) gen.append(controlFor(name, s, gen));
    $('speed-factor').value = s.pacing === 'max' ? 'max' : String(s.speed);
    syncEnded();
  }

  // A session that has ended: its controls disabled, a notice, and Reset.
  function syncEnded() {
    const s = app.focus;
    const over = !!s && ended(s);
    const notice = $('drive-ended');
    notice.hidden = !over;
    if (over) {
      $('drive-ended-text').textContent = s.closed
        ? `This session is ${s.state === 'lost' ? 'gone from the server' : 'closed'}: driving no longer reaches it.`
        : `This session ended at its duration, t = ${s.duration} s: keys and switches no longer act on it. Reset it to run again from t = 0.`;
      $('drive-ended-reset').hidden = s.closed;
    }
    for (const e of document.querySelectorAll('#drive-controls input, #drive-controls button, #drive-controls select, #generic-inputs input')) e.disabled = over || (e.id === 'tvd-toggle' && !(s && s.tvd));
    const pad = $('drive-pad');
    if (over) pad.setAttribute('aria-disabled', 'true');
    else pad.removeAttribute('aria-disabled');
  }

  function applyTvd(s, on) {
    const t = s.tvd;
    if (!t) return;
    const set = {};
    for (const n of t.inputs) set[n] = on ? t.on : t.off;
    for (const [n, v] of Object.entries(set)) setInput(n, v, [s]);
    s.tvdOn = on;
    const what = t.kind === 'enable' ? 'TVD' : 'open-loop TVD';
    log(s, { t: s.now(), kind: 'control', text: `${what} ${on ? 'on' : 'off'} (${Object.entries(set).map(([n, v]) => `${n} = ${v}`).join(', ')})` });
  }

  function toggleTvd() {
    const f = app.focus;
    if (!f || !f.tvd || ended(f)) return;
    const on = !f.tvdOn;
    for (const s of targets()) if (s.tvd) applyTvd(s, s === f ? on : !s.tvdOn);
    build();
    $('tvd-toggle').focus();
  }

  // One key press on an input: its key step (inputs.js) from its value now.
  function nudge(name, dir) {
    const f = app.focus;
    if (!f || !f.inputs.includes(name)) return false;
    const m = inputMeta(name, f.inputInfo && f.inputInfo.find((i) => i.name === name));
    if (!m || m.generic) return false;
    const live = f.store && f.store.has(name) ? f.store.last(name) : undefined;
    const cur = (f.values[name] !== undefined ? f.values[name] : live !== undefined ? live : name === 'mu' ? 1 : 0) * m.k;
    const v = Math.min(m.max, Math.max(m.min, cur + dir * m.key));
    setInput(name, v / m.k);
    const r = document.querySelector(`#drive-controls input[data-input="${name}"]`);
    if (r) { r.value = String(v); r.dispatchEvent(new Event('input')); }
    return true;
  }

  async function pauseResume() {
    const f = app.focus;
    if (!f || ended(f)) return;
    const type = f.state === 'paused' ? 'resume' : 'pause';
    for (const s of targets()) {
      try {
        const a = await app.conn.request({ type, session: s.id }, 'ack');
        s.state = a.state;
        log(s, { t: a.t, kind: 'control', text: type === 'pause' ? 'paused' : 'resumed', marker: null });
      } catch (e) { log(s, { t: s.now(), kind: 'error', text: e.message }); }
    }
    deps.renderBar();
  }

  const pad = $('drive-pad');
  pad.addEventListener('keydown', (e) => {
    let done = true;
    if (e.key === 'ArrowLeft') nudge('steer', +1);
    else if (e.key === 'ArrowRight') nudge('steer', -1);
    else if (e.key === 'ArrowUp') { if (!nudge('throttle', +1)) nudge('drive_torque', +1); }
    else if (e.key === 'ArrowDown') { if (!nudge('throttle', -1)) nudge('drive_torque', -1); }
    else if (e.key === 'b' || e.key === 'B') { if (!e.repeat) setInput('brake', 500); }
    else if (e.key === 't' || e.key === 'T') toggleTvd();
    else if (e.key === 'c' || e.key === 'C') { setInput('steer', 0); const r = document.querySelector('#drive-controls input[data-input=steer]'); if (r) { r.value = '0'; r.dispatchEvent(new Event('input')); } }
    else if (e.key === ' ') pauseResume();
    else done = false;
    if (done) e.preventDefault();
  });
  pad.addEventListener('keyup', (e) => { if (e.key === 'b' || e.key === 'B') setInput('brake', 0); });
  $('btn-pause').addEventListener('click', pauseResume);
  // Reset: the focused session (or, driving all, every open one) back to t = 0,
  // finished ones included.
  async function reset() {
    if (!app.focus) return;
    const all = $('drive-all').checked ? [...app.sessions.values()] : [app.focus];
    for (const s of all.filter((x) => !x.closed)) {
      try {
        const a = await app.conn.request({ type: 'reset', session: s.id }, 'ack');
        s.state = a.state;
        s.values = initialInputs(s.doc);
        s.touched.clear();
        s.controls = [];
        log(s, { t: 0, kind: 'session', text: 'reset to t = 0' });
      } catch (e) { log(s, { t: s.now(), kind: 'error', text: e.message }); }
    }
    build();
    deps.renderBar();
  }
  $('btn-reset').addEventListener('click', reset);
  $('drive-ended-reset').addEventListener('click', reset);
  $('btn-close').addEventListener('click', () => { if (app.focus) deps.closeSession(app.focus); });
  $('speed-factor').addEventListener('change', async () => {
    const v = $('speed-factor').value;
    for (const s of targets()) {
      const msg = v === 'max' ? { type: 'speed', session: s.id, pacing: 'max' } : { type: 'speed', session: s.id, factor: Number(v), pacing: 'realtime' };
      try {
        const a = await app.conn.request(msg, 'ack');
        s.speed = a.speed; s.pacing = a.pacing;
        log(s, { t: a.t, kind: 'control', text: `speed ${a.pacing === 'max' ? 'as fast as read' : `${a.speed}×`}`, marker: null });
      } catch (e) { log(s, { t: s.now(), kind: 'error', text: e.message }); }
    }
  });

  // Controls waiting to be sent (for the browser tests: a finished session queues none).
  app.drivePending = () => pendingSets.size + (flushTimer ? 1 : 0);
  return { build, syncEnded };
}
