// Display units, one choice for the whole page (the Units menu in the header):
// "engineering" shows what drivers and engineers read (deg, deg/s, km/h, kW, kJ),
// "si" the server's own SI units (rad, rad/s, m/s, W, J). The server's channel and
// KPI units are SI ("rad", "rad/s", "N*m", ...); each rule maps (name, SI unit) to
// a display unit and a scale factor; a quantity with no rule is shown in its own
// unit (later channels just work). Plots, readouts, sliders, Compare and the KPI
// table all ask here, so they always agree.

const DEG = 180 / Math.PI;
export const UNIT_SYSTEMS = { engineering: 'deg, km/h, kW', si: 'SI (rad, m/s, W)' };
const STORE_KEY = 'tvsim.units';

let system = 'engineering';
const listeners = [];

export function unitSystem() { return system; }

// Switches the page's units; listeners rebuild what they show.
export function setUnitSystem(s) {
  if (!UNIT_SYSTEMS[s] || s === system) return;
  system = s;
  try { globalThis.localStorage && globalThis.localStorage.setItem(STORE_KEY, s); } catch { /* private mode */ }
  for (const f of listeners) f(s);
}

export function onUnitSystem(f) { listeners.push(f); }

// The choice saved by an earlier visit (localStorage), if any.
export function loadUnitSystem() {
  try {
    const s = globalThis.localStorage && globalThis.localStorage.getItem(STORE_KEY);
    if (s && UNIT_SYSTEMS[s]) system = s;
  } catch { /* no storage */ }
  return system;
}

// name: a channel, input or KPI name (yaw_rate, max_yaw_rate, initial_speed, ...).
export function displayUnit(name, unit) {
  if (system === 'engineering') {
    if (unit === 'rad') return { unit: 'deg', k: DEG };
    if (unit === 'rad/s' && /^r$|(^|_)yaw_rate(_ref)?(_|$)/.test(name)) return { unit: 'deg/s', k: DEG };
    if (unit === 'm/s' && /^(vx|vy|v|speed)$|(^|_)speed(_|$)/.test(name)) return { unit: 'km/h', k: 3.6 };
    if (unit === 'W') return { unit: 'kW', k: 1e-3 };
    if (unit === 'J') return { unit: 'kJ', k: 1e-3 };
  }
  return { unit: prettyUnit(unit), k: 1 };
}

// The same for a KPI (unit first, as the KPI objects give it).
export function unitScale(unit, name) { return displayUnit(name || '', unit || ''); }

export function prettyUnit(u) {
  if (!u) return '';
  if (u === '1') return '–';
  return u.replace(/\*/g, '·').replace(/\^2/g, '²').replace(/\^3/g, '³');
}

// A number for a table or a readout: integers as they are, others with 3
// significant decimals; sci = false keeps tiny values fixed (readouts: -0.000).
export function fmt(v, digits = 3, sci = true) {
  if (v === null || v === undefined || !Number.isFinite(v)) return '–';
  const a = Math.abs(v);
  if (sci && Number.isInteger(v) && a < 1e7) return String(v);
  if (a < 1e-12 || (!sci && a < 0.5 * 10 ** -digits)) return (0).toFixed(digits);
  if (a >= 1e6 || (sci && a < 1e-3)) return v.toExponential(2);
  const d = a >= 100 ? 1 : a >= 10 ? 2 : digits;
  return v.toFixed(d);
}
