// What the page knows about live inputs. The server lists each session's inputs
// with their SI unit, range and starting value (`created.input_info`,
// docs/protocol.md); this table gives the known ones a slider in display units
// (deg, km/h, %). Another input gets a slider from input_info, or a number field
// when the server sends no input_info, so later inputs (tvd_enable, controller
// gains, ...) appear without page changes.

import { unitSystem, prettyUnit } from './units.js';

const DEG = Math.PI / 180;

// k: display = SI * k. min/max/step in display units (the "engineering" unit
// choice); si: the SI unit shown with the "si" choice (the same range, k = 1).
export const KNOWN_INPUTS = {
  steer: { label: 'Steering (road wheel)', unit: 'deg', si: 'rad', k: 1 / DEG, min: -12, max: 12, step: 0.05, key: 0.25 },
  throttle: { label: 'Throttle', unit: '%', si: '–', k: 100, min: 0, max: 100, step: 1, key: 5 },
  drive_torque: { label: 'Drive torque (motor)', unit: 'N·m', k: 1, min: -100, max: 400, step: 0.5, key: 2 },
  brake: { label: 'Brake', unit: 'N·m', k: 1, min: 0, max: 3000, step: 10, key: 100 },
  mu: { label: 'Road friction mu', unit: '–', k: 1, min: 0.05, max: 1.5, step: 0.05, key: 0.05 },
  tv_brake: { label: 'TV brake torque', unit: 'N·m', k: 1, min: 0, max: 200, step: 1, key: 5 },
  k_f: { label: 'Front share k_f', unit: '–', k: 1, min: 0, max: 1, step: 0.01, key: 0.05 },
  k_fl: { label: 'Front-left share k_fl', unit: '–', k: 1, min: 0, max: 1, step: 0.01, key: 0.05 },
  k_rl: { label: 'Rear-left share k_rl', unit: '–', k: 1, min: 0, max: 1, step: 0.01, key: 0.05 },
  yaw_moment: { label: 'Yaw moment command', unit: 'N·m', k: 1, min: -5000, max: 5000, step: 10, key: 100 },
  load_left: { label: 'Rig load, left', unit: 'N·m', k: 1, min: -1000, max: 1000, step: 1, key: 10 },
  load_right: { label: 'Rig load, right', unit: 'N·m', k: 1, min: -1000, max: 1000, step: 1, key: 10 },
  input_torque: { label: 'Rig input torque', unit: 'N·m', k: 1, min: -1000, max: 1000, step: 1, key: 10 },
  // The yaw controller's live parameters (the gains kp, ki get number fields).
  yaw_gain: { label: 'Yaw-rate reference gain', unit: '–', k: 1, min: 0, max: 2, step: 0.05, key: 0.05 },
  speed_target: { label: 'Speed target', unit: 'km/h', si: 'm/s', k: 3.6, min: 0, max: 200, step: 1, key: 5 },
};

// Inputs shown up front in the drive panel (when the session has them).
export const DRIVE_INPUTS = ['steer', 'throttle', 'drive_torque', 'brake', 'mu'];
export const RIG_INPUTS = ['input_torque', 'load_left', 'load_right'];

// A known input in the page's unit choice (units.js): the table's display units,
// or SI over the same range.
function known(name) {
  const m = KNOWN_INPUTS[name];
  if (!m || unitSystem() !== 'si' || m.k === 1) return m;
  const r = (v) => Number((v / m.k).toPrecision(6));
  return { ...m, unit: m.si, k: 1, min: r(m.min), max: r(m.max), step: r(m.step), key: r(m.key) };
}

export function inputMeta(name, info) {
  if (info && info.unit !== undefined) {
    // The server's metadata (created.input_info): SI units, shown as is
    // unless the table has a display conversion for this input.
    const k = known(name);
    if (k) return k;
    const span = info.max - info.min;
    // step 'any': a slider over 0 … 10⁷ must still hold the default 8000 exactly.
    return { label: name, unit: prettyUnit(info.unit), k: 1, min: info.min, max: info.max, step: 'any', key: span / 50, fromInfo: true };
  }
  return known(name) || { label: name, unit: '', k: 1, generic: true };
}

// How "TVD on/off" acts on a session, from what it lists. An explicit enable
// input wins (a later issue adds tvd_enable / controller_enable); otherwise the
// mechanism's actuator: the NTU brake TVD's tv_brake (off = 0 N·m, on = a chosen
// torque), in-wheel motors' left shares (off = 0.5, on = a chosen share).
export function tvdSpec(session) {
  const inputs = new Set(session.inputs);
  const ch = new Set(session.channels.map((c) => c.name));
  for (const name of ['tvd_enable', 'tv_enable', 'controller_enable']) {
    if (inputs.has(name)) return { kind: 'enable', inputs: [name], on: 1, off: 0, amountLabel: null };
  }
  const mech = session.mechanism;
  if (inputs.has('tv_brake') && (mech === 'ntu' || ch.has('brake_tv'))) {
    return { kind: 'magnitude', inputs: ['tv_brake'], off: 0, on: 30, amountLabel: 'TVD brake torque when on (N·m)', min: 0, max: 200, step: 1 };
  }
  if (inputs.has('k_fl') && inputs.has('k_rl') && (mech === 'in_wheel' || ch.has('motor_fl'))) {
    return { kind: 'share', inputs: ['k_fl', 'k_rl'], off: 0.5, on: 0.3, amountLabel: 'Left share when on (0.5 = even)', min: 0, max: 1, step: 0.01 };
  }
  return null;
}
