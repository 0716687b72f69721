// Scenario helpers (pure functions of documents): the builder's document, the
// manoeuvres as driver tables, what a document says about its inputs and TVD at
// t = 0, and locating a JSON pointer (from a validation error) in the editor's text.

const DEG = Math.PI / 180;

// Manoeuvres the builder writes itself, as driver tables (the core's own manoeuvres,
// presets.manoeuvres, are listed but not offered yet). Each returns the steer table
// (road wheel, rad) and its phases for the event log.
export const MANOEUVRES = {
  free: {
    label: 'Free driving (steer with the slider or keys)',
    doc: 'No steering table: the steering stays at zero until you drive.',
    steer: () => 0,
    phases: () => [],
  },
  step: {
    label: 'Step steer (ISO 7401 style)',
    doc: 'A steering step of the amplitude in 0.1 s at the start time, then held.',
    steer: (a, t0) => [[0, 0], [t0, 0], [t0 + 0.1, a]],
    phases: (t0) => [[0, 'straight'], [t0, 'steering step'], [t0 + 0.1, 'hold']],
  },
  circle: {
    label: 'Steady-state circle (ISO 4138 style)',
    doc: 'The steering ramps to the amplitude over 2 s and is held: a constant-radius circle.',
    steer: (a, t0) => [[0, 0], [t0, 0], [t0 + 2, a]],
    phases: (t0) => [[0, 'straight'], [t0, 'steering ramp'], [t0 + 2, 'steady circle']],
  },
  sine_dwell: {
    label: 'Sine with dwell (FMVSS 126 / ISO 19365 style, 0.7 Hz)',
    doc: 'Three quarters of a 0.7 Hz sine, a 0.5 s dwell at the second peak, back to zero.',
    steer: (a, t0) => {
      const f = 0.7, rows = [[0, 0], [t0, 0]];
      const t34 = 0.75 / f;
      for (let t = 0.02; t < t34; t += 0.02) rows.push([round(t0 + t), round(a * Math.sin(2 * Math.PI * f * t))]);
      rows.push([round(t0 + t34), -a], [round(t0 + t34 + 0.5), -a]);
      const tb = 0.25 / f; // back to zero as a quarter sine
      for (let t = 0.02; t < tb; t += 0.02) rows.push([round(t0 + t34 + 0.5 + t), round(-a * Math.cos(2 * Math.PI * f * t))]);
      rows.push([round(t0 + t34 + 0.5 + tb), 0]);
      return rows;
    },
    phases: (t0) => { const t34 = 0.75 / 0.7; return [[0, 'straight'], [t0, 'sine'], [t0 + t34, 'dwell'], [t0 + t34 + 0.5, 'return'], [t0 + t34 + 0.5 + 0.25 / 0.7, 'straight']]; },
  },
  lane_change: {
    label: 'Double lane change (open loop, ISO 3888-2 like)',
    doc: 'One steering sine period to change lane, 1 s straight, and one back (open loop, no path-following driver yet).',
    steer: (a, t0) => {
      const p = 2.0, rows = [[0, 0], [t0, 0]];
      for (let t = 0.05; t < p; t += 0.05) rows.push([round(t0 + t), round(a * Math.sin(2 * Math.PI * t / p))]);
      rows.push([round(t0 + p), 0], [round(t0 + p + 1), 0]);
      for (let t = 0.05; t < p; t += 0.05) rows.push([round(t0 + p + 1 + t), round(-a * Math.sin(2 * Math.PI * t / p))]);
      rows.push([round(t0 + 2 * p + 1), 0]);
      return rows;
    },
    phases: (t0) => [[0, 'straight'], [t0, 'lane change out'], [t0 + 2, 'in the other lane'], [t0 + 3, 'lane change back'], [t0 + 5, 'straight']],
  },
};

function round(v) { return Math.round(v * 1e6) / 1e6; }

// The core's own manoeuvres (presets.manoeuvres, driver.manoeuvre in
// docs/scenario.md) the builder writes, with the builder fields each takes (the
// scenario schema's manoeuvre_<type>); `replaces`: the page's steer table of the
// same test, not offered beside it, so each manoeuvre is listed once.
export const CORE_MANOEUVRES = {
  step_steer: { label: 'Step steer (ISO 7401)', fields: ['speed', 'start', 'steer'], replaces: 'step' },
  sine_with_dwell: { label: 'Sine with dwell (FMVSS 126)', fields: ['speed', 'start'], replaces: 'sine_dwell' },
  double_lane_change: { label: 'Double lane change (ISO 3888-2, path-following driver)', fields: ['speed'], replaces: 'lane_change' },
  steady_state_circular: { label: 'Steady-state circle (ISO 4138, constant radius)', fields: ['speed', 'start'], replaces: 'circle' },
  split_mu_acceleration: { label: 'Split-mu acceleration', fields: ['speed', 'start'] },
};

// The Manoeuvre list: [value, label, doc] once per manoeuvre. The core's own where
// the server lists them (presets.manoeuvres: name -> description), else the
// page's steer tables; free driving first.
export function manoeuvreOptions(presets) {
  const core = presets && presets.manoeuvres && typeof presets.manoeuvres === 'object' ? presets.manoeuvres : {};
  const out = [['free', MANOEUVRES.free.label, MANOEUVRES.free.doc]];
  const replaced = new Set();
  for (const [k, d] of Object.entries(core)) {
    const c = CORE_MANOEUVRES[k];
    const doc = typeof d === 'string' ? d : (d && d.doc) || '';
    out.push([k, c ? c.label : k.replace(/_/g, ' '), `The core's manoeuvre "${k}" (driver.manoeuvre): ${doc}`]);
    if (c && c.replaces) replaced.add(c.replaces);
  }
  for (const [k, m] of Object.entries(MANOEUVRES)) if (k !== 'free' && !replaced.has(k)) out.push([k, m.label, m.doc]);
  return out;
}

// A number field's value for the document: a number, or (when it is not one) the
// text itself, so that the server's validation names the field.
export function numField(el) {
  const s = el.value.trim();
  if (s === '') return undefined;
  const v = Number(s);
  return Number.isFinite(v) ? v : s;
}

// The builder's manoeuvre phases [[t, name], ...] for the event log (the core's
// manoeuvres report their own).
export function builderPhases(f) {
  if (!MANOEUVRES[f.man.value]) return [];
  const man = MANOEUVRES[f.man.value];
  const t0 = numField(f.tstart);
  return man.phases(typeof t0 === 'number' ? t0 : 1);
}

export function builderDoc(f) {
  const mech = f.mech.value;
  const tire = f.tire.value;
  const vehicle = tire ? { preset: f.vehicle.value, tire: { model: tire } } : f.vehicle.value;
  const kmh = numField(f.speed);
  const amp = numField(f.amp);
  const t0 = numField(f.tstart) ?? 1;
  const core = !MANOEUVRES[f.man.value] && f.man.value ? f.man.value : null;
  const man = MANOEUVRES[f.man.value] || MANOEUVRES.free;
  const doc = {
    name: f.name.value || 'dashboard_run',
    description: `Built in the dashboard: ${core ? (CORE_MANOEUVRES[core] || { label: core }).label : man.label}`,
    mode: 'vehicle',
    duration: numField(f.duration),
    vehicle,
    driveline: mech === 'in_wheel' ? { mechanism: mech } : { mechanism: mech, axle: f.axle.value },
    road: { mu: numField(f.mu) },
    driver: {
      initial_speed: typeof kmh === 'number' ? round(kmh / 3.6) : kmh,
      steer: typeof amp === 'number' ? man.steer(round(amp * DEG), typeof t0 === 'number' ? t0 : 1) : amp,
      drive_torque: numField(f.torque),
    },
  };
  if (core) {
    // The core's manoeuvre: it steers (and holds the speed) itself.
    const fields = (CORE_MANOEUVRES[core] || { fields: ['speed'] }).fields;
    const m = { type: core };
    // The manoeuvre's speed is the initial speed too (the core refuses both).
    if (fields.includes('speed')) { m.speed = doc.driver.initial_speed; delete doc.driver.initial_speed; }
    if (fields.includes('start')) m.start = t0;
    if (fields.includes('steer') && amp !== undefined) {
      if (typeof amp === 'number') { m.steer = round(Math.abs(amp) * DEG); if (amp < 0) m.direction = 'right'; } else m.steer = amp;
    }
    for (const k of Object.keys(m)) if (m[k] === undefined) delete m[k];
    doc.driver.manoeuvre = m;
    delete doc.driver.steer;
  }
  const tvd = numField(f.tvd);
  if (mech === 'ntu' && tvd !== undefined) doc.actuators = { tv_brake: tvd };
  if (mech === 'in_wheel' && tvd !== undefined) doc.actuators = { k_fl: tvd, k_rl: tvd };
  if (f.ctrl.value && f.ctrl.value !== 'off') {
    doc.controller = { mode: f.ctrl.value, enabled: true };
    for (const [path, v] of f.ctrlParams ? f.ctrlParams() : []) setPointer(doc, path, v);
  }
  for (const k of Object.keys(doc)) if (doc[k] === undefined) delete doc[k];
  for (const o of [doc.driver, doc.road]) for (const k of Object.keys(o)) if (o[k] === undefined) delete o[k];
  return doc;
}

// Sets the member a JSON pointer names, creating the objects on its way.
export function setPointer(doc, ptr, value) {
  const keys = splitPointer(ptr);
  let o = doc;
  for (const k of keys.slice(0, -1)) {
    if (!o[k] || typeof o[k] !== 'object') o[k] = {};
    o = o[k];
  }
  o[keys[keys.length - 1]] = value;
}

// ------------------------------------------------------------ controllers

// The controller modes the core offers (`tvsim presets`: controllers.modes, a list
// such as "off", "yaw_rate", "sideslip"); none from a server that does not list them.
export function controllerModes(presets) {
  const c = presets && presets.controllers;
  return c && Array.isArray(c.modes) ? c.modes.filter((m) => typeof m === 'string') : [];
}

// Where a controller parameter of the presets goes in a scenario: its own path
// when the presets give one, else /controller/<key>; the speed PI's gains are
// listed as speed_kp, speed_ki and live in /controller/speed (docs/scenario.md).
export function controllerParamPath(key, p) {
  if (p && typeof p.path === 'string') return p.path;
  const speed = /^speed_(.+)$/.exec(key);
  return speed ? `/controller/speed/${speed[1]}` : `/controller/${key.replace(/~/g, '~0').replace(/\//g, '~1')}`;
}

// The controller's parameters (controllers.params: key -> {default, unit, min,
// max, doc, input}) as rows for a form: type 'boolean' or 'number'.
export function controllerParams(presets) {
  const c = presets && presets.controllers;
  const params = c && c.params && typeof c.params === 'object' ? c.params : {};
  return Object.entries(params).filter(([, p]) => p && typeof p === 'object').map(([key, p]) => ({
    key,
    path: controllerParamPath(key, p),
    type: typeof p.default === 'boolean' ? 'boolean' : 'number',
    default: p.default,
    unit: p.unit,
    min: typeof p.min === 'number' ? p.min : undefined,
    max: typeof p.max === 'number' ? p.max : undefined,
    minExclusive: !!p.min_exclusive,
    input: p.input,
    doc: p.doc || '',
  }));
}

// The mechanism of a scenario document, when it says.
export function docMechanism(doc) {
  const d = doc && doc.driveline;
  return d && typeof d === 'object' ? d.mechanism : undefined;
}

export function docVehicle(doc) {
  if (!doc) return undefined;
  const v = doc.vehicle;
  if (typeof v === 'string') return v;
  if (v && typeof v === 'object') return v.preset || 'generic_sedan';
  return 'generic_sedan';
}

// The inputs' values at t = 0 as far as the document says: the core's defaults
// (docs/scenario.md) for absent fields, the constants given, and nothing for a field
// given as a time table (the slider then shows the scenario's value as it runs).
export function initialInputs(doc) {
  const out = {};
  if (!doc) return out;
  const rig = doc.mode === 'rig';
  const defaults = rig ? { input_torque: 0, load_left: 0, load_right: 0, tv_brake: 0 }
    : { steer: 0, drive_torque: 0, throttle: 0, brake: 0, mu: 1, tv_brake: 0, k_fl: 0.5, k_rl: 0.5, yaw_moment: 0 };
  Object.assign(out, defaults);
  for (const [sect, names] of [['driver', ['steer', 'drive_torque', 'throttle', 'brake']], ['actuators', ['tv_brake', 'k_f', 'k_fl', 'k_rl', 'yaw_moment', 'mu']], ['rig', ['input_torque', 'load_left', 'load_right']]]) {
    const o = doc[sect];
    if (!o || typeof o !== 'object') continue;
    for (const n of names) {
      if (!(n in o)) continue;
      if (typeof o[n] === 'number') out[n] = o[n];
      else delete out[n];
    }
  }
  if (doc.road && typeof doc.road.mu === 'number') out.mu = doc.road.mu;
  else if (doc.road && doc.road.mu !== undefined) delete out.mu; // per-wheel mu
  return out;
}

// Whether a document starts with its torque vectoring on: true, false, or null
// (a time table: the scenario's own until the user switches); undefined for a
// mechanism without a TVD command.
export function tvdStateFromDoc(doc) {
  if (doc && doc.controller && typeof doc.controller === 'object') return doc.controller.enabled !== false && doc.controller.mode !== 'off';
  const a = (doc && doc.actuators) || {};
  const mech = docMechanism(doc);
  if (mech !== 'ntu' && mech !== 'in_wheel') return undefined;
  const v = mech === 'ntu' ? a.tv_brake : a.k_fl;
  if (v === undefined) return false;
  if (typeof v === 'number') return mech === 'ntu' ? v > 0 : v !== 0.5;
  return null;
}

// A vehicle preset's geometry (for the top view) and limits (for the saturation
// the page marks itself), from the presets' defaults.
export function vehicleGeometry(presets, vehicle) {
  const v = presets && presets.vehicles && presets.vehicles[vehicle];
  const d = (k, dflt) => (v && v[k] && typeof v[k].default === 'number' ? v[k].default : dflt);
  const l = d('wheelbase', 2.6), f = d('front_weight_fraction', 0.5);
  return {
    geometry: { a: l * (1 - f), b: l * f, tf: d('track_front', 1.4), tr: d('track_rear', 1.4) },
    limits: { max_steer: d('max_steer', 0.6), motor_max: v && v.motor && v.motor.max_torque ? v.motor.max_torque.default : undefined },
  };
}

// "(vehicle, 6 s)" for a scenario list entry or document: the core's default mode
// (vehicle, docs/scenario.md) when it has none.
export function scenarioSummary(s) {
  const parts = [s && typeof s.mode === 'string' ? s.mode : 'vehicle'];
  if (s && typeof s.duration === 'number') parts.push(`${s.duration} s`);
  return parts.join(', ');
}

// The same scenario request with torque vectoring on or off (for "TVD on + TVD off"
// side by side). how = 'controller' (the default): the yaw-rate controller on or
// off, the scenario's own controller or else mode yaw_rate with the core's gains;
// 'open_loop': a constant actuator command (the scenario's own, else 30 N·m of TV
// brake or a 0.3 left share) against none.
export function withTvd(req, on, how = 'controller') {
  // A rig has no yaw to control: its TVD is the open-loop command.
  if (how === 'controller' && !(req.kind === 'scenario' && req.doc && req.doc.mode === 'rig')) {
    const out = { ...req, label: `${req.label} · TVD ${on ? 'on' : 'off'}`, tvdOn: on };
    if (req.kind === 'scenario') {
      out.doc = JSON.parse(JSON.stringify(req.doc));
      const c = out.doc.controller && typeof out.doc.controller === 'object' && out.doc.controller.mode !== 'off' ? out.doc.controller : { mode: 'yaw_rate' };
      out.doc.controller = { ...c, enabled: on };
    } else {
      out.overrides = { ...(req.overrides || {}), controller: { mode: 'yaw_rate', enabled: on } };
    }
    return out;
  }
  const mech = req.kind === 'scenario' ? docMechanism(req.doc) : req.mechanism;
  let act;
  if (mech === 'in_wheel') act = on ? {} : { k_fl: 0.5, k_rl: 0.5 };
  else act = on ? {} : { tv_brake: 0 };
  if (on && req.kind === 'scenario' && mech === 'ntu') {
    const cur = req.doc.actuators && req.doc.actuators.tv_brake;
    if (!cur) act = { tv_brake: 30 };
  }
  if (on && req.kind === 'scenario' && mech === 'in_wheel') {
    const cur = req.doc.actuators && req.doc.actuators.k_fl;
    if (cur === undefined || cur === 0.5) act = { k_fl: 0.3, k_rl: 0.3 };
  }
  const out = { ...req, label: `${req.label} · open-loop TVD ${on ? 'on' : 'off'}`, tvdOn: on };
  if (req.kind === 'scenario') {
    out.doc = JSON.parse(JSON.stringify(req.doc));
    out.doc.actuators = { ...(out.doc.actuators || {}), ...act };
    // The scenario's own yaw controller would replace the command: off in both runs.
    if (out.doc.controller && typeof out.doc.controller === 'object') out.doc.controller.enabled = false;
  } else {
    out.overrides = { ...(req.overrides || {}), ...(Object.keys(act).length ? { actuators: act } : {}) };
  }
  return out;
}

// ------------------------------------------------------------ JSON pointers

function unescapePtr(s) { return s.replace(/~1/g, '/').replace(/~0/g, '~'); }

export function splitPointer(p) {
  if (!p || p === '/') return [];
  return p.replace(/^\//, '').split('/').map(unescapePtr);
}

// Finds where the JSON pointer `ptr` is in `text`: the deepest existing node on its
// path. Returns {start, end, line, found: depth matched, full: whole path found}.
export function locatePointer(text, ptr) {
  const want = splitPointer(ptr);
  let best = { start: 0, end: 0, depth: -1 };
  let i = 0;
  const n = text.length;
  const ws = () => { while (i < n && /\s/.test(text[i])) i++; };
  const str = () => {
    const s0 = i;
    i++;
    while (i < n && text[i] !== '"') { if (text[i] === '\\') i++; i++; }
    i++;
    try { return JSON.parse(text.slice(s0, i)); } catch { return text.slice(s0 + 1, i - 1); }
  };
  const note = (path, start, end) => {
    if (path.length > want.length) return;
    for (let k = 0; k < path.length; k++) if (path[k] !== want[k]) return;
    if (path.length > best.depth) best = { start, end, depth: path.length };
  };
  const value = (path, keyStart) => {
    ws();
    const v0 = i;
    if (text[i] === '{') {
      i++;
      ws();
      if (text[i] === '}') { i++; note(path, keyStart ?? v0, i); return; }
      note(path, keyStart ?? v0, v0 + 1);
      for (;;) {
        ws();
        if (text[i] !== '"') throw new Error('key');
        const k0 = i;
        const key = str();
        ws();
        if (text[i] !== ':') throw new Error(':');
        i++;
        const p = path.concat(String(key));
        note(p, k0, i);
        value(p, k0);
        ws();
        if (text[i] === ',') { i++; continue; }
        if (text[i] === '}') { i++; break; }
        throw new Error('}');
      }
      return;
    }
    if (text[i] === '[') {
      i++;
      ws();
      note(path, keyStart ?? v0, v0 + 1);
      if (text[i] === ']') { i++; return; }
      for (let k = 0; ; k++) {
        const p = path.concat(String(k));
        ws();
        const e0 = i;
        note(p, e0, e0 + 1);
        value(p, e0);
        ws();
        if (text[i] === ',') { i++; continue; }
        if (text[i] === ']') { i++; break; }
        throw new Error(']');
      }
      return;
    }
    if (text[i] === '"') { str(); note(path, keyStart ?? v0, i); return; }
    while (i < n && !/[\s,\]}]/.test(text[i])) i++;
    note(path, keyStart ?? v0, i);
  };
  try { value([], undefined); } catch { /* partial: best so far */ }
  const line = text.slice(0, best.start).split('\n').length - 1;
  return { start: best.start, end: best.end, line, depth: best.depth, full: best.depth === want.length };
}

// Line and column (1-based) from a JSON.parse error or a server message.
export function syntaxLine(text, message) {
  let m = /line (\d+) column (\d+)/i.exec(message) || /line (\d+), column (\d+)/i.exec(message);
  if (m) return Number(m[1]) - 1;
  m = /position (\d+)/.exec(message);
  if (m) return text.slice(0, Number(m[1])).split('\n').length - 1;
  return 0;
}
