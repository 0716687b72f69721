// A live drive as a scenario `tvsim run` replays: the session's scenario with
// every control the page applied turned into a step in that input's time table
// at the simulated time the server's ack reported (docs/outputs.md,
// "Dashboard downloads"). Pure functions, no DOM.

// Where a scenario keeps each input's table (docs/scenario.md, Inputs).
const DRIVER = new Set(['steer', 'drive_torque', 'throttle', 'brake']);
const RIG = new Set(['load_left', 'load_right', 'input_torque']);

export function inputSection(name) {
  return DRIVER.has(name) ? 'driver' : RIG.has(name) ? 'rig' : 'actuators';
}

// RFC 7386 merge patch (how `create` applies `overrides` to a preset).
export function mergePatch(target, patch) {
  if (patch === null || typeof patch !== 'object' || Array.isArray(patch)) return clone(patch);
  const out = target && typeof target === 'object' && !Array.isArray(target) ? clone(target) : {};
  for (const [k, v] of Object.entries(patch)) {
    if (v === null) delete out[k];
    else out[k] = mergePatch(out[k], v);
  }
  return out;
}

function clone(v) {
  return v === undefined ? undefined : JSON.parse(JSON.stringify(v));
}

// The value a table holds just before time t (the left limit): a step at t
// ([t, a], [t, b]) gives a. A number is a constant table.
export function leftValue(table, t, fallback) {
  if (typeof table === 'number') return table;
  if (!Array.isArray(table) || !table.length) return fallback;
  let prev = null;
  for (const p of table) {
    if (p[0] < t) { prev = p; continue; }
    if (p[0] === t || !prev) return p[1];
    return prev[1] + (t - prev[0]) / (p[0] - prev[0]) * (p[1] - prev[1]);
  }
  return table[table.length - 1][1];
}

// doc: the scenario the session was created from (preset overrides applied).
// inputInfo: `created.input_info` (the values at t = 0). controls: the applied
// controls in order, [{t, set: {name: value}}], since the last reset.
export function replayScenario(doc, inputInfo, controls) {
  const out = clone(doc) || {};
  const changes = new Map(); // name -> [[t, value], ...] in time order
  for (const c of controls) {
    for (const [name, value] of Object.entries(c.set || {})) {
      if (!changes.has(name)) changes.set(name, []);
      const list = changes.get(name);
      // Two controls at one instant: the later one is what the session used.
      if (list.length && list[list.length - 1][0] === c.t) list[list.length - 1][1] = value;
      else list.push([c.t, value]);
    }
  }
  const initial = new Map((inputInfo || []).map((i) => [i.name, i.value]));
  for (const [name, list] of changes) {
    const sec = inputSection(name);
    const section = out[sec] && typeof out[sec] === 'object' ? out[sec] : (out[sec] = {});
    const orig = section[name];
    const first = list[0][0];
    const table = [];
    if (Array.isArray(orig)) for (const p of orig) if (p[0] < first) table.push([p[0], p[1]]);
    if (!table.length) table.push([0, leftValue(orig, 0, initial.get(name) ?? 0)]);
    let held = leftValue(orig, first, initial.get(name) ?? 0);
    for (const [t, v] of list) {
      if (t > 0 || table.length) {
        if (table[table.length - 1][0] === t) table.pop(); // never three pairs at one time
        if (t > 0) table.push([t, held]);
      }
      table.push([t, v]);
      held = v;
    }
    // A change at t = 0 replaces the start: drop the stale [0, x] before it.
    while (table.length > 1 && table[0][0] === 0 && table[1][0] === 0) table.shift();
    section[name] = table;
  }
  return out;
}
