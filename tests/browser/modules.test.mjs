// Unit tests of the dashboard's pure modules (web/js), with node's test runner:
// the rolling sample window, the time window, merging sessions for Compare, JSON
// pointers in the editor's text, sweep values, the builder's document.
//   node --test tests/browser/modules.test.mjs
import test from 'node:test';
import assert from 'node:assert/strict';

const web = new URL('../../web/js/', import.meta.url);
const { SampleStore } = await import(new URL('store.js', web));
const { TimeView, mergeSessions, resolveSeries, PLOT_DEFS } = await import(new URL('plots.js', web));
const { locatePointer, syntaxLine, builderDoc, MANOEUVRES, controllerModes, controllerParams, initialInputs, withTvd } = await import(new URL('scenario.js', web));
const { parseValues, parseDesignParam } = await import(new URL('batch.js', web));
const { displayUnit, fmt } = await import(new URL('units.js', web));
const { tvdSpec } = await import(new URL('inputs.js', web));
const { decodeFrame } = await import(new URL('protocol.js', web));

// A binary frame as docs/protocol.md lays it out (frame_binary), for decodeFrame.
function binaryFrame({ size, session, seq, k0, dt, dropped, epoch, rows }) {
  const n = rows.length, m = rows[0].length, head = Math.ceil((59 + session.length) / 8) * 8;
  const buf = new ArrayBuffer(head + n * m * size), v = new DataView(buf);
  [...'TVSF'].forEach((c, i) => v.setUint8(i, c.charCodeAt(0)));
  v.setUint8(4, 1); v.setUint8(5, size); v.setUint16(6, head, true);
  v.setBigUint64(8, BigInt(seq), true); v.setBigInt64(16, BigInt(k0), true);
  v.setFloat64(24, dt, true); v.setFloat64(32, k0 * dt, true); v.setBigUint64(40, BigInt(dropped), true);
  v.setUint32(48, epoch, true); v.setUint32(52, n, true); v.setUint16(56, m, true); v.setUint8(58, session.length);
  [...session].forEach((c, i) => v.setUint8(59 + i, c.charCodeAt(0)));
  rows.flat().forEach((x, i) => (size === 8 ? v.setFloat64(head + 8 * i, x, true) : v.setFloat32(head + 4 * i, x, true)));
  return buf;
}

test('binary frames decode to the JSON frame\'s fields and rows (f64 exact, f32 rounded)', () => {
  const rows = [[0.11, -3.3e-16, 16.7], [0.12, NaN, 16.71]];
  for (const [size, session] of [[8, 's_305842fb02a8b6fa670bdd6bb341ef83'], [4, 's_node1_' + 'a'.repeat(32)]]) {
    const f = decodeFrame(binaryFrame({ size, session, seq: 7, k0: 11, dt: 0.01, dropped: 2, epoch: 3, rows }));
    assert.deepEqual({ ...f, samples: undefined },
      { type: 'frame', session, seq: 7, k0: 11, dt: 0.01, dropped: 2, epoch: 3, samples: undefined, encoding: size === 8 ? 'f64' : 'f32' });
    const want = size === 8 ? rows : rows.map((r) => r.map((x) => Math.fround(x)));
    assert.deepEqual(f.samples, want);
  }
  const good = binaryFrame({ size: 8, session: 's_x', seq: 0, k0: 0, dt: 0.01, dropped: 0, epoch: 0, rows });
  const bad = good.slice(0); new DataView(bad).setUint8(0, 0x58); // not TVSF
  assert.equal(decodeFrame(bad), null);
  assert.equal(decodeFrame(good.slice(0, good.byteLength - 8)), null); // rows cut short
  assert.equal(decodeFrame(new ArrayBuffer(10)), null);
});

test('the sample store keeps the newest samples, contiguous, in fixed memory', () => {
  const st = new SampleStore(['t', 'v'], 5);
  const bytes = st.cols[0].byteLength;
  for (let k = 0; k < 23; k++) st.append([[k / 10, k]]);
  assert.equal(st.length, 5);
  assert.deepEqual(Array.from(st.col('v')), [18, 19, 20, 21, 22]);
  st.append([[2.3, 23], [2.4, 24], [2.5, 25]]);
  assert.deepEqual(Array.from(st.col('v')), [21, 22, 23, 24, 25]);
  st.append(Array.from({ length: 12 }, (_, i) => [3 + i / 10, 100 + i])); // more than the window at once
  assert.deepEqual(Array.from(st.col('v')), [107, 108, 109, 110, 111]);
  assert.equal(st.cols[0].byteLength, bytes);
  assert.equal(st.total, 38);
  assert.equal(st.last('v'), 111);
  assert.equal(st.lowerBound(3.85), 2); // t = 3.7 … 4.1: 3.9 is the first >= 3.85
  st.append([[4, null]]);
  assert.ok(Number.isNaN(st.last('v')));
  st.clear();
  assert.equal(st.length, 0);
});

test('the time window follows the newest sample, or stays where the user zoomed', () => {
  const v = new TimeView(10);
  assert.deepEqual(v.range(0, 3), [0, 10]);
  assert.deepEqual(v.range(0, 25), [15, 25]);
  assert.deepEqual(v.range(0, 0.3, 0.5), [0, 0.5]); // a run shorter than the window
  v.zoomTo(2, 4);
  assert.equal(v.follow, false);
  assert.deepEqual(v.range(0, 25), [2, 4]);
  v.pan(0.5, [2, 4]);
  assert.deepEqual(v.range(0, 25), [3, 5]);
  v.zoom(2, [3, 5]);
  assert.deepEqual(v.range(0, 25), [2, 6]);
  v.setFollow(true);
  v.setWindow(0);
  assert.deepEqual(v.range(1, 25), [1, 25]);
});

test('sessions merge onto the union of their times, with gaps', () => {
  const m = mergeSessions([{ x: [0, 0.01, 0.02], y: [1, 2, 3] }, { x: [0.01, 0.02, 0.03], y: [5, 6, 7] }]);
  assert.deepEqual(m.x, [0, 0.01, 0.02, 0.03]);
  assert.deepEqual(m.ys, [[1, 2, 3, null], [null, 5, 6, 7]]);
});

test('plot definitions pick channels by name and pattern (later channels appear)', () => {
  const act = PLOT_DEFS.find((d) => d.id === 'act');
  const chans = ['t', 'brake_tv', 'motor_main', 'clutch_rl', 'clutch_rr', 'torque_fl'].map((name) => ({ name, unit: 'N*m' }));
  assert.deepEqual(resolveSeries(act, chans).map((s) => s.name), ['brake_tv', 'motor_main', 'clutch_rl', 'clutch_rr']);
});

test('JSON pointers are found in the editor text', () => {
  const text = JSON.stringify({ a: 1, driveline: { mechanism: 'ntu', params: { r: 1, r3: -1 } }, driver: { steer: [[0, 0], [1, 0.02]] } }, null, 2);
  const lines = text.split('\n');
  let loc = locatePointer(text, '/driveline/params/r3');
  assert.ok(loc.full);
  assert.match(lines[loc.line], /"r3"/);
  assert.equal(text.slice(loc.start, loc.start + 4), '"r3"');
  loc = locatePointer(text, '/driver/steer/1/1');
  assert.ok(loc.full);
  assert.match(lines[loc.line], /0\.02/);
  loc = locatePointer(text, '/driveline/params/nope');   // the deepest existing parent
  assert.equal(loc.full, false);
  assert.match(lines[loc.line], /"params"/);
  loc = locatePointer('{"a~/b": 1}', '/a~0~1b');
  assert.ok(loc.full);
  assert.equal(locatePointer('{"a": [1, ', '/a/1').line, 0); // broken text: no crash
  assert.equal(syntaxLine('{\n"a": 1,,\n}', 'invalid JSON at line 2, column 8'), 1);
  assert.equal(syntaxLine('{\n"a": 1,,\n}', 'Unexpected token , in JSON at position 9'), 1);
});

test('sweep values: lists and start:step:end ranges', () => {
  assert.deepEqual(parseValues('0.4, 0.7, 1'), [0.4, 0.7, 1]);
  assert.deepEqual(parseValues('0.4:0.3:1.0'), [0.4, 0.7, 1]);
  assert.deepEqual(parseValues('0:10:40'), [0, 10, 20, 30, 40]);
  assert.deepEqual(parseValues('open ntu'), ['open', 'ntu']);
  assert.deepEqual(parseValues(''), []);
  assert.throws(() => parseValues('1:0:3'));
});

test('designed sweep parameters: ranges, log ranges and value lists', () => {
  assert.deepEqual(parseDesignParam('10..30'), { min: 10, max: 30 });
  assert.deepEqual(parseDesignParam(' 600 .. 2400 log'), { min: 600, max: 2400, scale: 'log' });
  assert.deepEqual(parseDesignParam('open, ayc'), { values: ['open', 'ayc'] });
  assert.deepEqual(parseDesignParam('0.4:0.3:1.0'), { values: [0.4, 0.7, 1] });
  assert.throws(() => parseDesignParam('30..10'));
  assert.throws(() => parseDesignParam(''));
});

test('the builder writes a scenario the core reads (units converted, bad numbers kept)', () => {
  const f = (value) => ({ value });
  const form = {
    name: f('x'), vehicle: f('toyota_new_ev'), tire: f('linear'), mech: f('ntu'), axle: f('rear'), mu: f('0.8'),
    speed: f('72'), torque: f('8'), man: f('step'), amp: f('2'), tstart: f('1'), tvd: f('20'), ctrl: f(''), duration: f('abc'),
  };
  const d = builderDoc(form);
  assert.deepEqual(d.vehicle, { preset: 'toyota_new_ev', tire: { model: 'linear' } });
  assert.equal(d.driver.initial_speed, 20);
  assert.deepEqual(d.driver.steer[2], [1.1, Math.round(2 * Math.PI / 180 * 1e6) / 1e6]);
  assert.deepEqual(d.actuators, { tv_brake: 20 });
  assert.equal(d.duration, 'abc'); // the server's validation names the field
  assert.equal(d.controller, undefined);
  form.mech = f('in_wheel'); form.tvd = f('0.3'); form.ctrl = f('yaw_rate');
  const d2 = builderDoc(form);
  assert.deepEqual(d2.driveline, { mechanism: 'in_wheel' });
  assert.deepEqual(d2.actuators, { k_fl: 0.3, k_rl: 0.3 });
  assert.deepEqual(d2.controller, { mode: 'yaw_rate', enabled: true });
  for (const m of Object.values(MANOEUVRES)) {
    const s = m.steer(0.03, 1);
    if (Array.isArray(s)) for (let i = 1; i < s.length; i++) assert.ok(s[i][0] > s[i - 1][0] || (i === 1 && s[i][0] >= s[i - 1][0]), `${m.label}: times increase`);
  }
});

test('display units and numbers', () => {
  assert.deepEqual(displayUnit('yaw_rate', 'rad/s').unit, 'deg/s');
  assert.deepEqual(displayUnit('omega_fl', 'rad/s').unit, 'rad/s');
  assert.deepEqual(displayUnit('vx', 'm/s'), { unit: 'km/h', k: 3.6 });
  assert.equal(displayUnit('torque_fl', 'N*m').unit, 'N·m');
  assert.equal(fmt(201), '201');
  assert.equal(fmt(-6.9e-18), '0.000');
  assert.equal(fmt(-2.8e-4, 3, false), '0.000'); // no "-0.000" in a readout
  assert.equal(fmt(0, 3, false), '0.000');
  assert.equal(fmt(2e-8), '2.00e-8');
});

test('the TVD switch drives what the session has', () => {
  const mk = (inputs, channels, mechanism) => ({ inputs, channels: channels.map((name) => ({ name })), mechanism });
  assert.deepEqual(tvdSpec(mk(['steer', 'tv_brake'], ['brake_tv'])).inputs, ['tv_brake']);
  assert.deepEqual(tvdSpec(mk(['steer', 'tv_brake', 'k_fl', 'k_rl'], ['motor_fl'], 'in_wheel')).inputs, ['k_fl', 'k_rl']);
  assert.deepEqual(tvdSpec(mk(['steer', 'tv_brake', 'controller_enable'], ['brake_tv'])).inputs, ['controller_enable']);
  assert.equal(tvdSpec(mk(['steer', 'tv_brake', 'k_fl', 'k_rl'], ['torque_fl'], 'open')), null);
});

test('the replay scenario turns applied controls into steps of the input tables', async () => {
  const { replayScenario, leftValue, mergePatch, inputSection } = await import(new URL('replay.js', web));
  assert.equal(leftValue([[0, 0], [1, 0], [1, 5]], 1), 0); // the left limit of a step
  assert.equal(leftValue([[0, 0], [2, 4]], 1), 2);
  assert.equal(leftValue(7, 3), 7);
  assert.equal(inputSection('steer'), 'driver');
  assert.equal(inputSection('input_torque'), 'rig');
  assert.equal(inputSection('tv_brake'), 'actuators');
  const doc = { duration: 5, driver: { steer: [[0, 0], [1, 0], [2, 0.02]], drive_torque: 6 } };
  const info = [{ name: 'steer', value: 0 }, { name: 'mu', value: 1 }, { name: 'drive_torque', value: 6 }];
  const out = replayScenario(doc, info, [
    { t: 1.5, set: { steer: 0.03 } },
    { t: 3, set: { steer: 0, mu: 0.5 } },
    { t: 3, set: { mu: 0.6 } }, // two controls at one instant: the later one holds
    { t: 0, set: { drive_torque: 9 } },
  ]);
  assert.deepEqual(out.driver.steer, [[0, 0], [1, 0], [1.5, 0.01], [1.5, 0.03], [3, 0.03], [3, 0]]);
  assert.deepEqual(out.actuators.mu, [[0, 1], [3, 1], [3, 0.6]]);
  assert.deepEqual(out.driver.drive_torque, [[0, 9]]);
  assert.deepEqual(doc.driver.steer, [[0, 0], [1, 0], [2, 0.02]], 'the session document is not changed');
  assert.deepEqual(mergePatch({ a: { b: 1, c: 2 }, d: 1 }, { a: { b: 3 }, d: null }), { a: { b: 3, c: 2 } });
});

test('the page writes MAT 5 files with valid, unique names', async () => {
  const { matFile, matName, uniqueNames } = await import(new URL('matfile.js', web));
  assert.equal(matName('link.case.omega'), 'link_case_omega');
  assert.equal(matName('/driver/steer'), 'driver_steer');
  assert.equal(matName('2x'), 'x2x');
  assert.deepEqual(uniqueNames(['a.b', 'a_b', 'units'], ['units']), ['a_b', 'a_b_2', 'units_2']);
  const bytes = matFile({ t: [0, 0.5], yaw_rate: [0, 0.1] }, { t: 's', yaw_rate: 'rad/s' }, '{}');
  assert.equal(new TextDecoder().decode(bytes.slice(0, 10)), 'MATLAB 5.0');
  assert.equal(String.fromCharCode(bytes[126], bytes[127]), 'IM');
  assert.equal((bytes.length - 128) % 8, 0, 'every element is padded to 8 bytes');
});

test('controllers come from the presets as the core describes them', () => {
  // The shape of `tvsim presets` (docs/rest.md): modes a list, params keyed by
  // their /controller key with default, unit, min, max.
  const presets = { controllers: {
    modes: ['off', 'yaw_rate', 'sideslip'],
    params: {
      enabled: { default: true, input: 'controller_enable', doc: 'initial value' },
      kp: { default: 8000, unit: 'N*m/(rad/s)', min: 0, max: 1e7, input: 'yaw_kp', doc: 'P gain' },
      mz_max: { default: 6000, unit: 'N*m', min: 0, max: 1e5, min_exclusive: true, doc: 'limit' },
      speed_kp: { default: 200, unit: 'N*m/(m/s)', min: 0, max: 1e6, doc: 'speed P gain' },
    },
  } };
  assert.deepEqual(controllerModes(presets), ['off', 'yaw_rate', 'sideslip']);
  assert.deepEqual(controllerModes({ controllers: { modes: {}, params: {} } }), []); // not a list: none
  assert.deepEqual(controllerModes(null), []);
  const rows = controllerParams(presets);
  assert.deepEqual(rows.map((r) => [r.key, r.path, r.type]), [
    ['enabled', '/controller/enabled', 'boolean'], ['kp', '/controller/kp', 'number'],
    ['mz_max', '/controller/mz_max', 'number'], ['speed_kp', '/controller/speed/kp', 'number']]);
  const kp = rows.find((r) => r.key === 'kp');
  assert.deepEqual([kp.min, kp.max, kp.unit, kp.default], [0, 1e7, 'N*m/(rad/s)', 8000]);
  assert.equal(rows.find((r) => r.key === 'mz_max').minExclusive, true);

  const f = (value) => ({ value });
  const form = {
    name: f('c'), vehicle: f('toyota_new_ev'), tire: f(''), mech: f('ntu'), axle: f('rear'), mu: f('1'),
    speed: f('60'), torque: f('8'), man: f('free'), amp: f('0'), tstart: f('1'), tvd: f('0'), ctrl: f('sideslip'), duration: f('5'),
    ctrlParams: () => [['/controller/kp', 9000], ['/controller/speed/kp', 150]],
  };
  assert.deepEqual(builderDoc(form).controller, { mode: 'sideslip', enabled: true, kp: 9000, speed: { kp: 150 } });
  form.ctrl = f('off'); // the core's default: no /controller at all
  assert.equal(builderDoc(form).controller, undefined);
});

test('what a document says about its inputs and TVD at t = 0', () => {
  const doc = { mode: 'vehicle', driveline: { mechanism: 'ntu' }, driver: { steer: [[0, 0], [1, 0.1]], drive_torque: 8 }, actuators: { tv_brake: 20 }, road: { mu: 0.8 } };
  const v = initialInputs(doc);
  assert.equal(v.steer, undefined); // a table: the scenario's own
  assert.deepEqual([v.drive_torque, v.tv_brake, v.mu, v.brake], [8, 20, 0.8, 0]);
  const req = { kind: 'scenario', doc, label: 'x' };
  // Open loop, as an explicit choice: a constant command against none.
  assert.deepEqual(withTvd(req, false, 'open_loop').doc.actuators, { tv_brake: 0 });
  assert.equal(withTvd(req, true, 'open_loop').doc.actuators.tv_brake, 20);
  assert.equal(withTvd({ ...req, doc: { ...doc, actuators: {} } }, true, 'open_loop').doc.actuators.tv_brake, 30);
  assert.equal(withTvd(req, true, 'open_loop').label, 'x · open-loop TVD on');
  const own = { kind: 'scenario', doc: { ...doc, controller: { mode: 'sideslip', kp: 1 } }, label: 'c' };
  assert.equal(withTvd(own, true, 'open_loop').doc.controller.enabled, false, 'the scenario\'s controller would override the command');
  // "TVD on" by default: the yaw controller, the scenario's own or yaw_rate.
  const ctrl = withTvd(own, false);
  assert.deepEqual(ctrl.doc.controller, { mode: 'sideslip', kp: 1, enabled: false });
  assert.equal(ctrl.label, 'c · TVD off');
  assert.deepEqual(withTvd(req, true).doc.controller, { mode: 'yaw_rate', enabled: true });
  assert.deepEqual(withTvd(req, true).doc.actuators, { tv_brake: 20 }, 'the actuators stay: the controller replaces them while on');
  assert.deepEqual(withTvd({ kind: 'preset', preset: 'p', label: 'p' }, false).overrides, { controller: { mode: 'yaw_rate', enabled: false } });
  assert.deepEqual(withTvd({ kind: 'scenario', doc: { mode: 'rig', driveline: { mechanism: 'ntu' } }, label: 'r' }, true).doc.actuators, { tv_brake: 30 }, 'a rig: open loop');
  assert.equal(doc.controller, undefined); // the request's document is not changed
});

test('a KPI the core could not compute is "not evaluated", in either form the core writes', async () => {
  const { kpiCell, kpiNotEvaluated, kpiPlotValue } = await import(new URL('batch.js', web));
  // The core's newer form, an older core's null, and a verdict reached without its inputs.
  const newer = { swd_yaw_rate_ratio_1s: { value: null, unit: '%', not_evaluated: 'the run ends 1.2 s after COS' }, swd_pass: { value: null, not_evaluated: 'ratios missing' } };
  assert.deepEqual(kpiCell(newer, 'swd_yaw_rate_ratio_1s'), { text: 'not evaluated', title: 'the run ends 1.2 s after COS', state: 'not-evaluated' });
  assert.equal(kpiCell(newer, 'swd_pass').title, 'ratios missing');
  const older = { swd_yaw_rate_ratio_1s: { value: null, unit: '%' }, swd_yaw_rate_ratio_1_75s: { value: 12, unit: '%' }, swd_lateral_displacement: { value: 2.9, unit: 'm' }, swd_stability_pass: false, swd_responsiveness_pass: true, swd_pass: false, max_yaw_rate: { value: 0.5, unit: 'rad/s' } };
  assert.equal(kpiCell(older, 'swd_pass').text, 'not evaluated');
  assert.match(kpiCell(older, 'swd_pass').title, /^swd_yaw_rate_ratio_1s not evaluated/);
  assert.equal(kpiCell(older, 'swd_stability_pass').text, 'not evaluated');
  assert.equal(kpiCell(older, 'swd_responsiveness_pass').text, 'pass');
  assert.equal(kpiNotEvaluated(older, 'absent_kpi'), 'the core did not compute it for this run');
  assert.equal(kpiPlotValue(older, 'swd_pass'), null);
  assert.equal(kpiPlotValue(older, 'swd_responsiveness_pass'), 1);
  assert.equal(kpiCell({ ...older, swd_yaw_rate_ratio_1s: { value: 20, unit: '%' } }, 'swd_pass').text, 'fail');
  assert.equal(kpiCell(older, 'max_yaw_rate').text, fmt(0.5 * 180 / Math.PI));
});

test('one unit choice: engineering units or SI, for channels, KPIs and sliders', async () => {
  const { setUnitSystem, unitSystem } = await import(new URL('units.js', web));
  const { inputMeta } = await import(new URL('inputs.js', web));
  assert.equal(unitSystem(), 'engineering');
  assert.deepEqual(displayUnit('max_yaw_rate', 'rad/s').unit, 'deg/s');
  assert.deepEqual(displayUnit('initial_speed', 'm/s').unit, 'km/h');
  assert.equal(inputMeta('steer').unit, 'deg');
  setUnitSystem('si');
  try {
    assert.deepEqual(displayUnit('yaw_rate', 'rad/s'), { unit: 'rad/s', k: 1 });
    assert.deepEqual(displayUnit('power_drive', 'W'), { unit: 'W', k: 1 });
    const st = inputMeta('steer');
    assert.equal(st.unit, 'rad');
    assert.ok(Math.abs(st.max - 12 * Math.PI / 180) < 1e-6 && st.k === 1);
    assert.equal(inputMeta('drive_torque').unit, 'N·m');
  } finally { setUnitSystem('engineering'); }
  // An input the table does not know: its range and a free step from input_info.
  assert.deepEqual(inputMeta('yaw_kp', { name: 'yaw_kp', unit: 'N*m/(rad/s)', min: 0, max: 1e7, value: 8000 }).step, 'any');
});

test('driving bursts fold into one log entry', async () => {
  const { foldInput, COALESCE_S } = await import(new URL('event-log.js', web));
  const b = new Map();
  const first = { t: 1, text: 'steer = 0.01 rad' };
  assert.equal(foldInput(b, first), null);
  for (let k = 1; k < 10; k++) assert.equal(foldInput(b, { t: 1 + k * 0.1, text: `steer = 0.0${k} rad` }), first);
  assert.equal(first.count, 10);
  assert.match(first.text, /^steer = 0\.09 rad \(10 changes, 1\.00–1\.90 s\)$/);
  assert.equal(foldInput(b, { t: 1.95, text: 'throttle = 0.2' }), null, 'another input: its own burst');
  assert.equal(foldInput(b, { t: 1.9 + COALESCE_S + 0.01, text: 'steer = 0 rad' }), null, 'a pause ends the burst');
  assert.equal(foldInput(b, { t: 0.1, text: 'steer = 0.02 rad' }), null, 'after a reset (time went back): a new burst');
});

test('the builder lists each manoeuvre once and writes the core\'s own', async () => {
  const { manoeuvreOptions, scenarioSummary } = await import(new URL('scenario.js', web));
  const presets = { manoeuvres: { step_steer: 'ISO 7401 step steer', sine_with_dwell: 'FMVSS 126', double_lane_change: 'ISO 3888-2', steady_state_circular: 'ISO 4138', split_mu_acceleration: 'split mu' } };
  const opts = manoeuvreOptions(presets).map((o) => o[0]);
  assert.deepEqual(opts, ['free', 'step_steer', 'sine_with_dwell', 'double_lane_change', 'steady_state_circular', 'split_mu_acceleration']);
  assert.deepEqual(manoeuvreOptions(null).map((o) => o[0]), ['free', 'step', 'circle', 'sine_dwell', 'lane_change'], 'an older server: the page\'s tables');
  const f = (value) => ({ value });
  const form = { name: f('m'), vehicle: f('toyota_new_ev'), tire: f(''), mech: f('ntu'), axle: f('rear'), mu: f('1'), speed: f('72'), torque: f('8'), man: f('step_steer'), amp: f('-1.5'), tstart: f('0.5'), tvd: f(''), ctrl: f('off'), duration: f('5') };
  const d = builderDoc(form);
  assert.deepEqual(d.driver.manoeuvre, { type: 'step_steer', speed: 20, start: 0.5, steer: Math.round(1.5 * Math.PI / 180 * 1e6) / 1e6, direction: 'right' });
  assert.equal(d.driver.steer, undefined);
  assert.equal(d.driver.initial_speed, undefined, 'the manoeuvre\'s speed is the initial speed');
  form.man = f('double_lane_change');
  assert.deepEqual(builderDoc(form).driver.manoeuvre, { type: 'double_lane_change', speed: 20 });
  assert.equal(scenarioSummary({ duration: 6 }), 'vehicle, 6 s');
  assert.equal(scenarioSummary({ mode: 'rig', duration: 0.5 }), 'rig, 0.5 s');
});

test('the page\'s schema validator agrees with python3-jsonschema on the scenario corpus', async () => {
  const fs = await import('node:fs');
  const { validate } = await import(new URL('schema.js', web));
  const src = new URL('../../', import.meta.url);
  const schema = JSON.parse(fs.readFileSync(new URL('docs/schema/scenario.schema.json', src), 'utf8'));
  const dir = (d) => fs.readdirSync(new URL(d, src)).filter((f) => f.endsWith('.json')).map((f) => [f, new URL(`${d}${f}`, src)]);
  for (const [f, u] of [...dir('scenarios/'), ...dir('tests/data/good/')]) {
    const errs = validate(schema, JSON.parse(fs.readFileSync(u, 'utf8')));
    assert.deepEqual(errs.map((e) => e.message), [], `${f} is valid`);
  }
  // The bad corpus: those a schema can state fail it (tests/data/bad/SEMANTIC lists the rest).
  const semantic = new Set(fs.readFileSync(new URL('tests/data/bad/SEMANTIC', src), 'utf8').split('\n').filter((l) => l.trim() && !l.startsWith('#')).map((l) => l.split('\t')[0]));
  let failing = 0;
  for (const [f, u] of dir('tests/data/bad/')) {
    let doc;
    try { doc = JSON.parse(fs.readFileSync(u, 'utf8')); } catch { continue; } // not JSON: the editor's syntax check
    const errs = validate(schema, doc);
    if (semantic.has(f)) assert.deepEqual(errs.map((e) => e.message), [], `${f} (SEMANTIC) passes the schema`);
    else { assert.ok(errs.length, `${f} fails the schema`); failing++; }
  }
  assert.ok(failing > 50, `${failing} bad documents fail the schema`);
  // Messages name the field, the rule and the value.
  const errs = validate(schema, { duration: 5, road: { muu: 1 }, driveline: { mechanism: 'ntu', params: { r3: -1 } } });
  assert.ok(errs.some((e) => e.path === '/road/muu' && /unknown field 'muu' \(did you mean 'mu'\?\)/.test(e.message)), JSON.stringify(errs));
  assert.ok(errs.some((e) => e.path === '/driveline/params/r3' && /must be (>|>=) 0.* got -1/.test(e.message)), JSON.stringify(errs));
  const rig = validate(schema, { mode: 'rig', duration: 1, driver: {} });
  assert.ok(rig.some((e) => e.path === '/driver' && /not allowed here when mode is "rig"/.test(e.message)), JSON.stringify(rig));
});

test('completion: field names and enum values at the cursor, from the schema', async () => {
  const fs = await import('node:fs');
  const { contextAt, fieldsAt, valuesAt } = await import(new URL('schema.js', web));
  const schema = JSON.parse(fs.readFileSync(new URL('../../docs/schema/scenario.schema.json', import.meta.url), 'utf8'));
  let text = '{\n  "road": { "m';
  let c = contextAt(text, text.length);
  assert.deepEqual([c.kind, c.segs, c.prefix, c.from], ['key', ['road'], 'm', text.length - 2]);
  assert.ok(fieldsAt(schema, {}, ['road']).some((f) => f.name === 'mu' && /\[?1\]?|friction/i.test(f.doc + f.unit)));
  text = '{ "duration": 5, "driveline": { "mechanism": "';
  c = contextAt(text, text.length);
  assert.deepEqual([c.kind, c.segs], ['value', ['driveline', 'mechanism']]);
  const mechs = valuesAt(schema, { duration: 5, driveline: {} }, ['driveline', 'mechanism']);
  for (const m of ['open', 'ntu', 'in_wheel']) assert.ok(mechs.includes(m), `${m} in ${mechs}`);
  // The mechanism chooses the params offered; fields already there are left out.
  const ntu = fieldsAt(schema, { driveline: { mechanism: 'ntu', params: { r3: 0.04 } } }, ['driveline', 'params']).map((f) => f.name);
  assert.ok(!ntu.includes('r3') && ntu.length > 0, ntu.join());
  const top = fieldsAt(schema, { mode: 'rig' }, []).map((f) => f.name);
  assert.ok(top.includes('rig') && !top.includes('driver'), `rig mode offers ${top}`);
  text = '{ "mode": ';
  c = contextAt(text, text.length);
  assert.deepEqual([c.kind, c.segs], ['value', ['mode']]);
  assert.deepEqual(valuesAt(schema, {}, ['mode']), ['vehicle', 'rig']);
  text = '{ "driver": { "steer": [[0, 0], [1, 0.1]], "';
  c = contextAt(text, text.length);
  assert.deepEqual([c.kind, c.segs, c.prefix], ['key', ['driver'], '']);
});

const docsJs = await import(new URL('docs.js', web));

test('the docs list is docs/*.md, and references link only to it, by section', async () => {
  const fs = await import('node:fs');
  const onDisk = fs.readdirSync(new URL('../../docs/', import.meta.url)).filter((f) => f.endsWith('.md')).sort();
  assert.deepEqual([...docsJs.DOCS].sort(), onDisk);
  const refs = docsJs.docRefs('Ankinovich et al. 2020 §5 (physics.md §2.4): see physics.md §1, §1b and §3.6; scenario.md, CONTRIBUTING.md §2');
  const links = refs.filter((r) => r.doc).map((r) => [r.text, r.doc, r.section]);
  assert.deepEqual(links, [['physics.md §2.4', 'physics.md', '2.4'], ['physics.md §1', 'physics.md', '1'], ['§1b', 'physics.md', '1b'], ['§3.6', 'physics.md', '3.6'], ['scenario.md', 'scenario.md', null]]);
  assert.equal(refs.map((r) => r.text).join(''), 'Ankinovich et al. 2020 §5 (physics.md §2.4): see physics.md §1, §1b and §3.6; scenario.md, CONTRIBUTING.md §2');
  assert.equal(docsJs.docHref('physics.md', '3.3'), 'docs.html?doc=physics.md#sec-3-3');
});

test('the Markdown reader: headings with anchors, blocks, and no raw HTML or script links', () => {
  const b = docsJs.parseMarkdown('# Top\n\n## 3.3 Reduced form (null space)\n\ntext with `code` and **bold**, *em*, [ok](physics.md#sec-1) [bad](javascript:alert(1)) [up](../README.md) <https://example.org>\n\n- one\n  - nested\n- two\n\n1. first\n2. second\n\n| a | b |\n|---|--:|\n| `x|y` | <b>2</b> |\n\n```c\nint <x>;\n```\n\n> quoted\n\n## Top\n');
  const h = docsJs.headings(b);
  assert.deepEqual(h.map((x) => [x.id, x.alt]), [['top', null], ['33-reduced-form-null-space', 'sec-3-3'], ['top-1', null]]);
  assert.deepEqual(b.map((x) => x.t), ['h', 'h', 'p', 'ul', 'ol', 'table', 'code', 'quote', 'h']);
  const links = [];
  const walk = (nodes) => { for (const n of nodes) { if (n.t === 'link') links.push(n.href); if (n.c) walk(n.c); } };
  walk(b[2].inl);
  assert.deepEqual(links, ['docs.html?doc=physics.md#sec-1', 'https://example.org']);
  assert.equal(docsJs.plainText(b[2].inl).includes('bad'), true); // the refused link's text stays
  assert.equal(b[3].items.length, 2);
  assert.equal(b[3].items[0][1].t, 'ul');
  assert.deepEqual(b[5].align, ['', 'right']);
  assert.equal(docsJs.plainText(b[5].rows[0][0]), 'x|y');
  assert.equal(docsJs.plainText(b[5].rows[0][1]), '<b>2</b>'); // HTML is text
  assert.equal(b[6].text, 'int <x>;');
  assert.equal(docsJs.linkTarget('javascript:alert(1)'), null);
  assert.equal(docsJs.linkTarget('nope.md'), null);
  // Every bundled document parses and its numbered sections have their anchors.
  const fsm = process.getBuiltinModule ? process.getBuiltinModule('node:fs') : null;
  if (fsm) {
    const phys = docsJs.headings(docsJs.parseMarkdown(fsm.readFileSync(new URL('../../docs/physics.md', import.meta.url), 'utf8')));
    for (const s of ['sec-1', 'sec-1b', 'sec-2-4', 'sec-3-3', 'sec-4-6', 'sec-5']) assert.ok(phys.some((x) => x.alt === s), s);
  }
});
