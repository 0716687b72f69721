// The scenario builder on the Start view: vehicle, tire model, mechanism, axle,
// road mu, manoeuvre and controller, its lists filled from the server's presets
// (so mechanisms added to the core appear without page changes).

import { $, el } from './dom.js';
import { MANOEUVRES, builderDoc, builderPhases } from './scenario.js';

const FIELDS = { name: 'b-name', vehicle: 'b-vehicle', tire: 'b-tire', mech: 'b-mech', axle: 'b-axle', mu: 'b-mu', speed: 'b-speed', torque: 'b-torque', man: 'b-man', amp: 'b-amp', tstart: 'b-tstart', tvd: 'b-tvd', ctrl: 'b-ctrl', duration: 'b-duration' };

export function initBuilder(app) {
  const B = {};
  for (const [k, id] of Object.entries(FIELDS)) B[k] = $(id);
  const p = app.presets || { vehicles: {}, tires: {}, mechanisms: {} };
  for (const v of Object.keys(p.vehicles || {})) B.vehicle.append(el('option', { value: v, text: v }));
  B.vehicle.value = 'toyota_new_ev' in (p.vehicles || {}) ? 'toyota_new_ev' : B.vehicle.value;
  B.tire.append(el('option', { value: '', text: "the vehicle's own" }));
  for (const t of Object.keys(p.tires || {})) B.tire.append(el('option', { value: t, text: t }));
  for (const [m, d] of Object.entries(p.mechanisms || {})) {
    if (m === 'custom') continue; // needs links and elements: the JSON editor's job
    B.mech.append(el('option', { value: m, text: d && d.doc ? `${m}: ${d.doc}` : m }));
  }
  B.mech.value = 'ntu' in (p.mechanisms || {}) ? 'ntu' : B.mech.value;
  const mans = p.manoeuvres ? Object.fromEntries(Object.entries(p.manoeuvres).map(([k, v]) => [k, { label: v.doc || k }])) : null;
  for (const [k, m] of Object.entries(MANOEUVRES)) B.man.append(el('option', { value: k, text: m.label }));
  if (mans) for (const [k, m] of Object.entries(mans)) if (!MANOEUVRES[k]) B.man.append(el('option', { value: k, text: `${m.label} (core)`, disabled: true }));
  fillControllers(B, p.controllers ? Object.keys(p.controllers) : app.controllerModes || []);
  const onMech = () => {
    const m = B.mech.value;
    const lbl = document.querySelector('label[for=b-tvd]');
    B.tvd.disabled = !(m === 'ntu' || m === 'in_wheel');
    lbl.textContent = m === 'in_wheel' ? 'TVD: left share k_fl = k_rl (0.5 = even)' : m === 'ntu' ? 'TVD brake torque tv_brake (N·m)' : 'TVD command (this mechanism has none)';
    if (m === 'in_wheel' && (Number(B.tvd.value) > 1 || B.tvd.value === '0')) B.tvd.value = '0.5';
    if (m === 'ntu' && Number(B.tvd.value) > 0 && Number(B.tvd.value) <= 1) B.tvd.value = '0';
    B.axle.disabled = m === 'in_wheel';
    if (m === 'in_wheel' && B.torque.value === '8') B.torque.value = '40';
  };
  B.mech.addEventListener('change', onMech);
  onMech();
  const onMan = () => {
    $('b-man-doc').textContent = (MANOEUVRES[B.man.value] || {}).doc || '';
    B.amp.disabled = B.tstart.disabled = B.man.value === 'free';
  };
  B.man.addEventListener('change', onMan);
  onMan();

  probeControllers(app).then((modes) => { app.controllerModes = modes; fillControllers(B, modes); });
  return { doc: () => builderDoc(B), phases: () => builderPhases(B) };
}

function fillControllers(B, modes) {
  B.ctrl.textContent = '';
  const list = modes.filter((m) => m !== 'off');
  B.ctrl.append(el('option', { value: '', text: list.length ? 'none' : 'none (no controllers in this build yet)' }));
  for (const c of list) B.ctrl.append(el('option', { value: c, text: c.replace(/_/g, ' ') }));
  B.ctrl.disabled = !list.length;
}

// Which controller modes the core knows: from the presets when they list them,
// else from the server's own validation of a probe (a create it refuses, over the
// WebSocket, so no session starts and no request fails in the console).
async function probeControllers(app) {
  if (app.presets && app.presets.controllers) return Object.keys(app.presets.controllers);
  try {
    await app.conn.request({ type: 'create', paused: true, scenario: { mode: 'vehicle', duration: 1, controller: { mode: '?' } } }, 'created')
      .then((c) => app.conn.request({ type: 'close', session: c.session }, 'closed'));
  } catch (e) {
    const m = /must be one of ([^,]+(?:, [^,]+)*), got/.exec(e.message || '');
    if (m && /\/controller\/mode/.test(e.path || '')) return m[1].split(/,\s*/).map((x) => x.replace(/^['"]|['"]$/g, ''));
  }
  return [];
}
