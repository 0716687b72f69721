// Unit tests of the pure parts of the dashboard's Compare view (web/js/compare.js)
// plot export (web/js/plotexport.js) and the saved layout (web/js/layout.js),
// with node's test runner:
//   node --test tests/browser/compare-modules.test.mjs
import test from 'node:test';
import assert from 'node:assert/strict';

const web = new URL('../../web/js/', import.meta.url);
const { differenceOnA, kpiRows, kpiValue, kpiUnit } = await import(new URL('compare.js', web));
const { setUnitSystem } = await import(new URL('units.js', web));
const { plotSVG, niceTicks } = await import(new URL('plotexport.js', web));
const { liveLayout, orderPlots } = await import(new URL('layout.js', web));

test('B − A on A\'s times: B interpolated linearly, gaps outside B, never extrapolated', () => {
  // B = 10 t on its own times; A = 1 everywhere on others.
  const bx = [0.1, 0.3, 0.6, 1.0], by = bx.map((t) => 10 * t);
  const ax = [0, 0.1, 0.2, 0.45, 0.6, 0.99, 1.0, 1.2];
  const d = differenceOnA(ax, ax.map(() => 1), bx, by);
  const want = [null, 0, 1, 3.5, 5, 8.9, 9, null];
  assert.equal(d.length, want.length);
  d.forEach((v, i) => (want[i] === null ? assert.equal(v, null) : assert.ok(Math.abs(v - want[i]) < 1e-12, `at ${ax[i]}: ${v}, want ${want[i]}`)));
  // A NaN on either side is a gap; identical runs differ by exactly 0.
  assert.deepEqual(differenceOnA([0, 1], [NaN, 2], [0, 1], [3, 2]), [null, 0]);
  assert.deepEqual(differenceOnA([0, 0.5], [1, 1], [], []), [null, null]);
  assert.deepEqual(differenceOnA([0.5], [1], [0.5], [4]), [3]);
});

test('KPIs: numbers, booleans, null and not evaluated, as the core writes them', () => {
  assert.deepEqual(kpiValue({ value: 2, unit: 's' }), { kind: 'num', value: 2, unit: 's' });
  assert.deepEqual(kpiValue(true), { kind: 'bool', value: true });
  assert.equal(kpiValue(null).kind, 'none');
  assert.deepEqual(kpiValue({ value: null, unit: '1', not_evaluated: 'the run ended before the completion of steer' }), { kind: 'none', why: 'the run ended before the completion of steer', unit: '1' });
  assert.equal(kpiValue({ value: NaN }).kind, 'none');
  assert.deepEqual(kpiUnit('max_yaw_rate', 'rad/s'), { unit: 'deg/s', k: 180 / Math.PI });
  assert.deepEqual(kpiUnit('max_wheel_speed_difference', 'rad/s'), { unit: 'rad/s', k: 1 });
  assert.deepEqual(kpiUnit('final_speed', 'm/s'), { unit: 'km/h', k: 3.6 });
  // The page's one unit choice (js/units.js) holds for the KPIs too.
  setUnitSystem('si');
  try {
    assert.deepEqual(kpiUnit('max_yaw_rate', 'rad/s'), { unit: 'rad/s', k: 1 });
    assert.deepEqual(kpiUnit('final_speed', 'm/s'), { unit: 'm/s', k: 1 });
  } finally { setUnitSystem('engineering'); }
});

test('KPI rows: the change in percent of |A|, the absolute change, and what was not evaluated', () => {
  const a = { max_sideslip: { value: 0.01, unit: 'rad' }, energy: { value: -2000, unit: 'J' }, zero: { value: 0, unit: 'N*m' },
    tiny: { value: 3e-13, unit: 'N*m' }, small: { value: 1e-6, unit: 'N*m' }, swd_pass: false, ratio: null, skipped: { value: null, not_evaluated: 'needs sine_with_dwell' } };
  const b = { max_sideslip: { value: 0.015, unit: 'rad' }, energy: { value: -1000, unit: 'J' }, zero: { value: 3, unit: 'N*m' },
    tiny: { value: 2, unit: 'N*m' }, small: { value: 2e-6, unit: 'N*m' }, swd_pass: true, ratio: { value: 0.2, unit: '1' }, skipped: { value: null, not_evaluated: 'needs sine_with_dwell' }, only_b: { value: 1, unit: 's' } };
  const rows = Object.fromEntries(kpiRows(a, b).map((r) => [r.name, r]));
  assert.deepEqual(Object.keys(rows), ['max_sideslip', 'energy', 'zero', 'tiny', 'small', 'swd_pass', 'ratio', 'skipped', 'only_b']);
  assert.equal(rows.max_sideslip.unit, 'deg');
  assert.ok(Math.abs(rows.max_sideslip.percentValue - 50) < 1e-9);
  assert.ok(Math.abs(rows.max_sideslip.deltaValue - 0.005 * 180 / Math.PI) < 1e-12);
  assert.equal(rows.max_sideslip.percent, '+50.00 %');
  // Percent of |A|: a negative A that rises is a positive change.
  assert.equal(rows.energy.unit, 'kJ');
  assert.ok(Math.abs(rows.energy.percentValue - 50) < 1e-9);
  assert.equal(rows.energy.delta, '+1');
  assert.equal(rows.zero.percent, 'A is 0');
  assert.equal(rows.tiny.percent, 'A ≈ 0'); // round-off: no +1e9 %
  assert.equal(rows.tiny.percentValue, null);
  assert.equal(rows.tiny.delta, '+2.000');
  assert.ok(Math.abs(rows.small.percentValue - 100) < 1e-9); // at the floor: a percent
  assert.equal(rows.zero.percentValue, null);
  assert.equal(rows.zero.delta, '+3');
  assert.equal(rows.swd_pass.a, 'no');
  assert.equal(rows.swd_pass.b, 'yes');
  assert.equal(rows.swd_pass.delta, 'changed');
  assert.equal(rows.ratio.a, 'not evaluated');
  assert.equal(rows.ratio.b, '0.200');
  assert.equal(rows.ratio.percent, '–');
  assert.deepEqual(rows.skipped.notEvaluated, ['A: needs sine_with_dwell', 'B: needs sine_with_dwell']);
  assert.equal(rows.only_b.a, 'not evaluated');
});

test('plot SVG: axes, ticks, labels, legend and one path per series, with gaps', () => {
  const svg = plotSVG({
    title: 'Yaw rate & <its> reference', width: 500, height: 200,
    x: { min: 0, max: 10, label: 't (s)' }, y: { min: -1, max: 1, label: 'deg/s' }, y2: { min: 0, max: 100, label: 'kJ' },
    series: [
      { label: 'yaw rate (deg/s)', color: '#1f5fbf', axis: 'y', x: [0, 5, 10], y: [-1, 0, 1], width: 1.5, points: 0 },
      { label: 'energy (kJ)', color: '#d9480f', axis: 'y2', x: [0, 5, 10], y: [0, null, 100], width: 1.5, points: 0 },
      { label: 'runs', color: '#2b8a3e', axis: 'y', x: [2, 4], y: [0.5, 0.25], width: 0, points: 6 },
    ],
    markers: [{ t: 5, color: '#b3261e' }, { t: 20, color: '#000' }],
  });
  assert.match(svg, /^<svg xmlns="http:\/\/www.w3.org\/2000\/svg" width="500" height="\d+"/);
  assert.match(svg, /Yaw rate &amp; &lt;its&gt; reference/);
  const paths = [...svg.matchAll(/<path class="series" data-series="(\d)" data-label="([^"]*)" d="([^"]*)"/g)];
  assert.equal(paths.length, 2);
  // Plot area: x 64 … 500 − 64, y 32 … 24 + 200 − 40.
  assert.equal(paths[0][3], 'M64 184L250 108L436 32');
  // A null splits the path: two moves, no line through the gap.
  assert.equal(paths[1][3], 'M64 184M436 32');
  assert.equal((svg.match(/<circle /g) || []).length, 2);
  assert.equal((svg.match(/class="marker"/g) || []).length, 1); // the one inside the window
  for (const l of ['t (s)', 'deg/s', 'kJ', 'yaw rate (deg/s)', 'energy (kJ)', 'runs']) assert.ok(svg.includes(`>${l}<`), l);
  assert.deepEqual(niceTicks(0, 10, 5).ticks, [0, 2, 4, 6, 8, 10]);
  assert.deepEqual(niceTicks(-0.3, 0.3, 3).ticks.map((v) => Math.round(v * 10) / 10), [-0.2, 0, 0.2]);
  assert.deepEqual(niceTicks(1, 1).ticks, []);
});

test('layout: the saved Live layout is checked member by member; unknown plots come last', () => {
  assert.deepEqual(liveLayout(null), { order: [], hidden: [], large: [], window: null, any: null });
  assert.deepEqual(liveLayout({ order: ['speed', 'yaw', 'speed'], hidden: ['split'], large: ['yaw'], window: 30, any: 'vx' }),
    { order: ['speed', 'yaw'], hidden: ['split'], large: ['yaw'], window: 30, any: 'vx' });
  // Wrong shapes are dropped one by one, never thrown.
  assert.deepEqual(liveLayout({ order: 5, hidden: 'yaw', large: [1], window: 7, any: '' }), { order: [], hidden: [], large: [], window: null, any: null });
  assert.deepEqual(liveLayout([1, 2]), liveLayout(null));
  assert.deepEqual(orderPlots(['yaw', 'slip', 'speed', 'any'], ['speed', 'gone', 'yaw']), ['speed', 'yaw', 'slip', 'any']);
  assert.deepEqual(orderPlots(['yaw', 'slip'], []), ['yaw', 'slip']);
});
