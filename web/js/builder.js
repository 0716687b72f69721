// The scenario builder on the Start view: vehicle, tire model, mechanism, axle,
// road mu, manoeuvre and controller (its mode and parameters), its lists filled
// from the server's presets (so mechanisms and controllers added to the core
// appear without page changes).

import { $, el, setTextWithDocLinks } from './dom.js';
import { CORE_MANOEUVRES, builderDoc, builderPhases, controllerModes, controllerParams, manoeuvreOptions, numField } from './scenario.js';
import { prettyUnit } from './units.js';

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
  const mans = manoeuvreOptions(p);
  for (const [k, label] of mans) B.man.append(el('option', { value: k, text: label }));
  app.controllerModes = fillControllers(B, p);
  B.ctrlParams = buildControllerParams(p);
  const onCtrl = () => { $('b-ctrl-params').hidden = B.ctrl.value === 'off'; };
  B.ctrl.addEventListener('change', onCtrl);
  onCtrl();
  const onMech = () => {
    const m = B.mech.value;
    const lbl = document.querySelector('label[for=b-tvd]');
    B.tvd.disabled = !(m === 'ntu' || m === 'in_wheel');
    lbl.textContent = m === 'in_wheel' ? 'TVD: left share k_fl = k_rl (0.5 = even)' : m === 'ntu' ? 'TVD brake torque tv_brake (N·m)' : 'TVD command (this mechanism has none)';
    if (m === 'in_wheel' && (Number(B.tvd.value) > 1 || B.tvd.value === '0')) B.tvd.value = '0.5';
    if (m === 'ntu' && Number(B.tvd.value) > 0 && Number(B.tvd.value) <= 1) B.tvd.value = '0';
    B.axle.disabled = m === 'in_wheel';
    if (m === 'in_wheel' && B.torque.value === '8') B.torque.value = '40';
    const d = (p.mechanisms || {})[m];
    setTextWithDocLinks($('b-mech-doc'), d && d.doc ? `${m}: ${d.doc}` : '');
  };
  B.mech.addEventListener('change', onMech);
  onMech();
  const onMan = () => {
    const m = mans.find((x) => x[0] === B.man.value);
    setTextWithDocLinks($('b-man-doc'), m ? m[2] : '');
    const core = CORE_MANOEUVRES[B.man.value];
    // The fields the manoeuvre reads: a core manoeuvre its own (sine with dwell
    // sizes its steer from the car; the lane change starts at its gate).
    B.amp.disabled = B.man.value === 'free' || (!!core && !core.fields.includes('steer')) || (!core && !!(p.manoeuvres || {})[B.man.value]);
    B.tstart.disabled = B.man.value === 'free' || (!!core && !core.fields.includes('start'));
  };
  B.man.addEventListener('change', onMan);
  onMan();

  return { doc: () => builderDoc(B), phases: () => builderPhases(B) };
}

// The Controller list: exactly the modes the core lists (presets.controllers.modes).
function fillControllers(B, presets) {
  const modes = controllerModes(presets);
  B.ctrl.textContent = '';
  for (const m of modes) B.ctrl.append(el('option', { value: m, text: m === 'off' ? 'off (no yaw controller)' : m.replace(/_/g, ' ') }));
  if (!modes.includes('off')) B.ctrl.prepend(el('option', { value: 'off', text: modes.length ? 'off (no yaw controller)' : 'off (this server lists no controllers)' }));
  B.ctrl.value = 'off';
  B.ctrl.disabled = !modes.some((m) => m !== 'off');
  return modes;
}

// A control per controller parameter (presets.controllers.params), its unit in the
// label and, for a number with a range, a slider over [min, max] beside the field.
// Returns the [path, value] pairs that differ from the core's defaults.
function buildControllerParams(presets) {
  const grid = $('b-ctrl-grid');
  grid.textContent = '';
  const rows = [];
  for (const p of controllerParams(presets)) {
    const id = `b-cp-${p.key.replace(/[^a-z0-9_]/gi, '_')}`;
    const unit = p.unit && p.type === 'number' ? ` (${prettyUnit(p.unit)})` : '';
    grid.append(el('label', { for: id, title: p.doc, text: `${p.key}${unit}` }));
    if (p.type === 'boolean') {
      const cb = el('input', { id, type: 'checkbox', 'data-path': p.path, 'data-param': p.key, title: p.doc });
      cb.checked = !!p.default;
      grid.append(cb);
      rows.push(() => (cb.checked !== !!p.default ? [p.path, cb.checked] : null));
      continue;
    }
    const num = el('input', { id, type: 'number', step: 'any', value: p.default !== undefined ? String(p.default) : '', min: p.min, max: p.max, 'data-path': p.path, 'data-param': p.key, title: p.doc });
    const cell = el('div', { class: 'param-ctl' });
    if (p.min !== undefined && p.max !== undefined && p.max > p.min) {
      const range = el('input', { id: `${id}-range`, type: 'range', min: String(p.min), max: String(p.max), step: String((p.max - p.min) / 1000), value: String(p.default !== undefined ? p.default : p.min), 'aria-label': `${p.key}${unit}, slider`, tabindex: '-1' });
      range.addEventListener('input', () => { num.value = range.value; });
      num.addEventListener('input', () => { if (Number.isFinite(Number(num.value))) range.value = num.value; });
      cell.append(range);
    }
    cell.append(num);
    grid.append(cell);
    rows.push(() => {
      const v = numField(num);
      return v === undefined || v === p.default ? null : [p.path, v];
    });
  }
  return () => rows.map((r) => r()).filter(Boolean);
}
