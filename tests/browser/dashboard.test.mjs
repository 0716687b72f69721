#!/usr/bin/env node
// Browser tests of the dashboard (web/): playwright-core drives Debian's chromium,
// headless, against the real `tvsim serve` on a free loopback port.
//
//   node dashboard.test.mjs --tvsim build/server/tvsim --source . --out build/screenshots
//
// Needs: `npm ci` in web/ (uPlot) and in tests/browser/ (playwright-core), and
// chromium (apt-get install chromium; TVSIM_CHROMIUM overrides the path). Tests
// wait for behaviour (a readout's sign, a row count), never for a time.
// Prints "N passed, M failed" last and exits 1 on any failure.

import fs from 'node:fs';
import path from 'node:path';
import { runTests, openPage, useBuilder, waitFor, fail, consoleProblems, OUT } from './lib.mjs';

const plotPoints = (page, id) => page.$eval(`.plot-box[data-plot="${id}"]`, (b) => Number(b.dataset.points || 0));

// ------------------------------------------------------------------ tests

const tests = [];
const test = (name, fn) => tests.push({ name, fn });

test('the page loads without console errors; a preset streams into every plot; dragging zooms them all', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  const before = consoleProblems.length;
  const opts = await page.$$eval('#bundled-select option', (o) => o.map((x) => x.value));
  if (!opts.includes('ntu_vehicle_brake')) fail(`the bundled list lacks ntu_vehicle_brake: ${opts}`);
  await page.selectOption('#bundled-select', 'ntu_vehicle_brake');
  await page.fill('#start-duration', '600'); // not the preset's 8 s: a busy machine must not see it end first
  await page.click('#start-btn');
  await waitFor(page, () => document.getElementById('tab-live').getAttribute('aria-selected') === 'true', null, 'the Live view');
  const ids = ['yaw', 'slip', 'wspeed', 'wtorque', 'split', 'act', 'ymoment', 'power'];
  for (const id of ids) if (!(await page.$(`.plot-box[data-plot="${id}"]`))) fail(`no plot "${id}"`);
  await waitFor(page, () => Number(document.querySelector('.plot-box[data-plot="yaw"]').dataset.points) > 0, null, 'the first samples');
  // The live view subscribes with binary frames (float32, docs/protocol.md frame_binary).
  const binary = await page.evaluate(() => window.tvsim.conn.binaryFrames);
  if (!(binary > 0)) fail(`the Live view's frames came as ${binary} binary messages`);
  const first = {};
  for (const id of ids) first[id] = await plotPoints(page, id);
  // Every plot grows; on a loaded machine the 8 s session may already have ended
  // when the counts were first read, and then every plot must hold its samples.
  await waitFor(page, (f) => {
    const ended = /finished/.test(document.getElementById('session-list').textContent);
    const count = (id) => Number(document.querySelector(`.plot-box[data-plot="${id}"]`).dataset.points);
    return Object.entries(f).every(([id, n]) => count(id) > n || (ended && count(id) > 0 && count(id) === count('yaw')));
  }, first, 'every plot\'s point count to grow');
  // Each plot draws (uPlot's own data) once it is on screen: plots out of sight
  // are not redrawn until they are scrolled to.
  const all = await page.evaluate(() => window.tvsim.livePlots.map((p) => p.id));
  for (const id of all) {
    await page.$eval(`.plot-box[data-plot="${id}"]`, (b) => b.scrollIntoView());
    await waitFor(page, (i) => { const p = window.tvsim.livePlots.find((x) => x.id === i); return p.u && p.u.data[0].length > 0; }, id, `the ${id} plot to draw when scrolled into view`);
  }
  await page.$eval('#main', (m) => m.scrollIntoView());
  // Zoom by dragging on a plot: every plot leaves "follow" for the dragged range;
  // the Follow button brings them back.
  const over = await page.$('.plot-box[data-plot="yaw"] .u-over');
  const bb = await over.boundingBox();
  await page.mouse.move(bb.x + bb.width * 0.2, bb.y + bb.height / 2);
  await page.mouse.down();
  await page.mouse.move(bb.x + bb.width * 0.5, bb.y + bb.height / 2, { steps: 5 });
  await page.mouse.up();
  await waitFor(page, () => !window.tvsim.liveView.follow, null, 'the drag to zoom');
  const z = await page.evaluate(() => { const v = window.tvsim.liveView; const p = window.tvsim.livePlots.find((x) => x.id === 'slip'); return { min: v.min, max: v.max, pmin: p.u.scales.x.min, pmax: p.u.scales.x.max }; });
  if (!(z.max > z.min)) fail(`the zoomed range is ${z.min}..${z.max}`);
  await waitFor(page, (r) => { const p = window.tvsim.livePlots.find((x) => x.id === 'slip'); return Math.abs(p.u.scales.x.min - r.min) < 1e-6 && Math.abs(p.u.scales.x.max - r.max) < 1e-6; }, z, 'the other plots to follow the zoom');
  if ((await page.$eval('#win-follow', (b) => b.getAttribute('aria-pressed'))) !== 'false') fail('the Follow button does not show that the view is zoomed');
  await page.click('#win-follow');
  await waitFor(page, () => window.tvsim.liveView.follow, null, 'following again');
  if (consoleProblems.length > before) fail(`console errors: ${consoleProblems.slice(before).join(' | ')}`);
  await page.close();
});

test('steering flips the yaw rate\'s sign in the readout and the plot; the TVD switch shows in the log and the torque plot', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'free', 'b-speed': 60, 'b-torque': 8, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 600, 'b-name': 'drive_test' });
  await page.selectOption('#start-speed', '4'); // more history in the screenshot; waits stay on behaviour
  await page.click('#start-btn');
  await waitFor(page, () => document.querySelector('#ro-yaw_rate') && !Number.isNaN(Number(document.querySelector('#ro-yaw_rate').dataset.value)), null, 'the yaw-rate readout');
  // Keyboard driving: the drive pad takes the arrow keys (0.25 deg per press).
  await page.focus('#drive-pad');
  for (let i = 0; i < 8; i++) await page.keyboard.press('ArrowLeft');
  const steerOut = await page.$eval('#in-steer-out', (o) => o.textContent);
  if (!/^2\.0+ deg/.test(steerOut)) fail(`the steering slider shows ${steerOut} after 8 left presses`);
  await waitFor(page, () => Number(document.querySelector('#ro-yaw_rate').dataset.value) > 0.5, null, 'a positive (left) yaw rate in the readout');
  await waitFor(page, () => { const p = window.tvsim.livePlots.find((x) => x.id === 'yaw'); const y = p.u.data[1]; return y.length && y[y.length - 1] > 0.5; }, null, 'a positive yaw rate at the end of the plot');
  // The slider, now: to -2 deg.
  await page.$eval('#in-steer', (r) => { r.value = '-2'; r.dispatchEvent(new Event('input')); });
  await waitFor(page, () => Number(document.querySelector('#ro-yaw_rate').dataset.value) < -0.5, null, 'a negative (right) yaw rate in the readout');
  await waitFor(page, () => { const p = window.tvsim.livePlots.find((x) => x.id === 'yaw'); const y = p.u.data[1]; return y.length && y[y.length - 1] < -0.5; }, null, 'a negative yaw rate at the end of the plot');
  // The whole run kept (a busy machine may have scrolled the left turn out of 10 s).
  await page.selectOption('#win-select', '0');
  const bothSigns = () => { const y = Array.from(window.tvsim.livePlots.find((x) => x.id === 'yaw').u.data[1]); return Math.min(...y) < -0.5 && Math.max(...y) > 0.5; };
  await waitFor(page, bothSigns, null, 'the yaw plot to show both signs over the whole run');
  await page.selectOption('#win-select', '10');
  const inputs = await page.$$eval('#event-log li[data-kind=input] .text', (l) => l.map((x) => x.textContent));
  if (!inputs.some((t) => /^steer = /.test(t))) fail(`no steer input in the event log: ${inputs}`);

  // TVD: the rear torque difference (right - left) in the torque plot.
  const diff = () => page.evaluate(() => {
    const p = window.tvsim.livePlots.find((x) => x.id === 'wtorque');
    const names = p.names, d = p.u.data;
    const rl = d[1 + names.indexOf('torque_rl')], rr = d[1 + names.indexOf('torque_rr')];
    return rr[rr.length - 1] - rl[rl.length - 1];
  });
  const off = await diff();
  if (await page.$eval('#tvd-toggle', (b) => b.getAttribute('aria-checked')) !== 'false') fail('the TVD switch is not off at the start');
  await page.focus('#drive-pad');
  await page.keyboard.press('t');
  await waitFor(page, () => [...document.querySelectorAll('#event-log li[data-kind=control] .text')].some((t) => /^open-loop TVD on/.test(t.textContent)), null, 'the "open-loop TVD on" entry in the event log');
  await waitFor(page, () => [...document.querySelectorAll('#event-log li[data-kind=input] .text')].some((t) => /^tv_brake = 30/.test(t.textContent)), null, 'the server\'s tv_brake input event');
  await waitFor(page, (o) => {
    const p = window.tvsim.livePlots.find((x) => x.id === 'wtorque');
    const d = p.u.data, n = p.names;
    const rl = d[1 + n.indexOf('torque_rl')], rr = d[1 + n.indexOf('torque_rr')];
    return rr[rr.length - 1] - rl[rl.length - 1] > o + 10;
  }, off, `the rear torque difference to grow with the TVD on (it was ${off.toFixed(1)} N·m)`);
  const marks = await page.evaluate(() => window.tvsim.livePlots.find((x) => x.id === 'wtorque').markers.length);
  if (!marks) fail('the torque plot has no marker for the TVD switch');
  if (await page.$eval('#tvd-toggle', (b) => b.getAttribute('aria-checked')) !== 'true') fail('the TVD switch does not say on');
  const on = await diff();
  await page.screenshot({ path: path.join(OUT, 'live.png') });
  await page.click('#tvd-toggle');
  await waitFor(page, () => [...document.querySelectorAll('#event-log li[data-kind=control] .text')].some((t) => /^open-loop TVD off/.test(t.textContent)), null, 'the "open-loop TVD off" entry in the event log');
  await waitFor(page, (o) => {
    const p = window.tvsim.livePlots.find((x) => x.id === 'wtorque');
    const d = p.u.data, n = p.names;
    const rl = d[1 + n.indexOf('torque_rl')], rr = d[1 + n.indexOf('torque_rr')];
    return rr[rr.length - 1] - rl[rl.length - 1] < o - 10;
  }, on, `the rear torque difference to shrink with the TVD off (it was ${on.toFixed(1)} N·m)`);
  // Pause and resume answer with the session's state.
  await page.click('#btn-pause');
  await waitFor(page, () => document.querySelector('.sess-chip[aria-current=true] .state').textContent === 'paused', null, 'the paused state');
  await page.click('#btn-pause');
  await waitFor(page, () => document.querySelector('.sess-chip[aria-current=true] .state').textContent === 'running', null, 'the running state');
  // Downloads (docs/outputs.md): the replay scenario has the drive's steer and
  // tv_brake changes as table steps; the CSV and the MAT-file hold the samples.
  const grab = async (id) => {
    const [dl] = await Promise.all([page.waitForEvent('download', { timeout: 20000 }), page.click(id)]);
    return fs.readFileSync(await dl.path());
  };
  const replay = JSON.parse(String(await grab('#dl-scenario')));
  const steer = replay.driver && replay.driver.steer;
  if (!Array.isArray(steer) || !steer.some((p, i) => i > 0 && p[0] > 0 && p[0] === steer[i - 1][0])) fail(`the replay scenario has no steer step: ${JSON.stringify(steer)}`);
  const tvb = replay.actuators && replay.actuators.tv_brake;
  if (!Array.isArray(tvb) || !tvb.some((p) => p[1] === 30)) fail(`the replay scenario has no tv_brake step to 30: ${JSON.stringify(tvb)}`);
  const lines = String(await grab('#dl-csv')).split('\n');
  if (lines[0].split(',')[0] !== 't' || lines[1].split(',')[0] !== 's' || lines.length < 50) fail(`the CSV download: ${lines.slice(0, 2)}`);
  const mat = await grab('#dl-mat');
  if (mat.subarray(0, 10).toString() !== 'MATLAB 5.0' || mat.length < 1000) fail(`the MAT download starts ${mat.subarray(0, 16)}`);
  await page.close();
});

test('a bad scenario shows the server\'s error at the field it names', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  // A bundled scenario opens in the editor, when the server sends its document.
  const docs = await page.evaluate(async () => (await fetch('/api/v1/scenarios/ntu_vehicle_brake')).ok);
  await page.selectOption('#bundled-select', 'ntu_vehicle_brake');
  await page.check('input[name=source][value=json]');
  if (docs) await waitFor(page, () => /"name": "ntu_vehicle_brake"/.test(document.getElementById('json-editor').value), null, 'the bundled scenario in the editor');
  // JSON editor: the error marks the line of the field and says the rule.
  const doc = { name: 'bad', mode: 'vehicle', vehicle: 'toyota_new_ev', driver: { initial_speed: 10 }, driveline: { mechanism: 'ntu', axle: 'rear', params: { r: 0.032, r3: -0.01 } } };
  const text = JSON.stringify(doc, null, 2);
  const line = text.split('\n').findIndex((l) => l.includes('"r3"'));
  await page.fill('#json-editor', text);
  await page.click('#start-btn');
  const sel = '.hl-msg[data-path="/driveline/params/r3"]';
  await page.waitForSelector(sel, { timeout: 15000 });
  const msg = await page.$eval(sel, (m) => ({ text: m.textContent, line: Number(m.dataset.line) }));
  if (!/r3: must be > 0, got -0.01/.test(msg.text)) fail(`the message at the field says "${msg.text}"`);
  if (msg.line !== line) fail(`the error marks line ${msg.line + 1}, the field is on line ${line + 1}`);
  if (await page.$eval('#json-editor', (t) => t.getAttribute('aria-invalid')) !== 'true') fail('the editor is not marked invalid');
  const caret = await page.$eval('#json-editor', (t) => t.value.slice(t.selectionStart, t.selectionEnd));
  if (!caret.includes('r3')) fail(`the selection is "${caret}", not the field`);
  if (await page.$eval('#json-gutter', (g) => g.querySelector('.bad') && Number(g.querySelector('.bad').dataset.line)) !== line) fail('the gutter does not mark the line');
  if (await page.$eval('#tab-live', (t) => t.getAttribute('aria-selected')) === 'true') fail('a bad scenario started a session');

  // An unknown field points at its key.
  await page.fill('#json-editor', JSON.stringify({ mode: 'vehicle', vehicel: 'toyota_new_ev' }, null, 2));
  await page.click('#start-btn');
  await page.waitForSelector('.hl-msg[data-path="/vehicel"][data-line="2"]', { timeout: 15000 });

  // A JSON syntax error points at its line.
  await page.fill('#json-editor', '{\n  "mode": "vehicle",\n  "duration": 5,,\n  "vehicle": "toyota_new_ev"\n}');
  await page.click('#start-btn');
  await page.waitForSelector('.hl-msg[data-line="2"]', { timeout: 15000 });

  // The builder: the error appears beside the input.
  await useBuilder(page, { 'b-mu': 5 });
  await page.click('#start-btn');
  await page.waitForSelector('#b-mu + .field-error[data-path="/road/mu"]', { timeout: 15000 });
  const fe = await page.$eval('#b-mu + .field-error', (p) => p.textContent);
  if (!/\/road\/mu/.test(fe)) fail(`the builder's error says "${fe}"`);
  if (await page.$eval('#b-mu', (i) => i.getAttribute('aria-invalid')) !== 'true') fail('the mu input is not marked invalid');
  const described = await page.$eval('#b-mu', (i) => document.getElementById(i.getAttribute('aria-describedby')).textContent);
  if (described !== fe) fail('the input is not described by its error');
  await page.close();
});

test('the builder offers the core\'s controller modes and parameters (from presets, no probing)', async ({ ctx, base }) => {
  // Every WebSocket message the page sends, from before its scripts run.
  const page = await openPage(ctx, base, {
    beforeLoad: (p) => p.addInitScript(() => {
      window.__sent = [];
      const send = WebSocket.prototype.send;
      WebSocket.prototype.send = function (data) { window.__sent.push(String(data)); return send.call(this, data); };
    }),
  });
  const presets = await page.evaluate(async () => (await (await fetch('/api/v1/presets')).json()).controllers);
  if (!presets || !Array.isArray(presets.modes)) fail(`GET /api/v1/presets has no controllers.modes list: ${JSON.stringify(presets)}`);
  await page.check('input[name=source][value=builder]');
  const offered = await page.$$eval('#b-ctrl option', (o) => o.map((x) => x.value));
  if (JSON.stringify(offered) !== JSON.stringify(presets.modes)) fail(`the Controller list offers ${JSON.stringify(offered)}, the core's modes are ${JSON.stringify(presets.modes)}`);
  if (await page.$eval('#b-ctrl', (s) => s.disabled)) fail('the Controller list is disabled');
  // The parameters appear with a mode, each with its unit, ranged as the core says.
  if (!(await page.$eval('#b-ctrl-params', (f) => f.hidden))) fail('controller parameters are shown with the controller off');
  await page.selectOption('#b-ctrl', 'yaw_rate');
  if (await page.$eval('#b-ctrl-params', (f) => f.hidden)) fail('no controller parameters with the yaw-rate controller chosen');
  for (const [key, p] of Object.entries(presets.params || {})) {
    const ctl = await page.$(`#b-ctrl-grid [data-param="${key}"]`);
    if (!ctl) fail(`no control for the controller parameter ${key}`);
    const label = await page.$eval(`#b-ctrl-grid label[for="${await ctl.getAttribute('id')}"]`, (l) => l.textContent);
    const unit = (p.unit || '').replace(/\*/g, '·');
    if (typeof p.default === 'number' && p.unit && p.unit !== '1' && !label.includes(unit)) fail(`the label of ${key} says "${label}", not its unit ${unit}`);
    if (typeof p.min === 'number' && typeof p.max === 'number') {
      const r = await page.$eval(`#b-ctrl-grid [data-param="${key}"]`, (i) => { const s = i.parentElement.querySelector('input[type=range]'); return s && [Number(s.min), Number(s.max)]; });
      if (!r || r[0] !== p.min || r[1] !== p.max) fail(`the slider of ${key} spans ${r}, the core's range is [${p.min}, ${p.max}]`);
    }
  }
  // The builder writes /controller/mode, and a changed gain at its own key.
  await page.fill('#b-ctrl-grid [data-param="kp"]', '9000');
  const doc = await page.evaluate(() => { document.getElementById('json-from-builder').click(); return JSON.parse(document.getElementById('json-editor').value); });
  if (!doc.controller || doc.controller.mode !== 'yaw_rate') fail(`the builder's document has controller ${JSON.stringify(doc.controller)}`);
  if (doc.controller.kp !== 9000 || 'ki' in doc.controller) fail(`only the changed gain is written: ${JSON.stringify(doc.controller)}`);
  const creates = await page.evaluate(() => window.__sent.filter((m) => /"type":"create"/.test(m)));
  if (creates.length) fail(`the page sent a create before Start was pressed: ${creates.join(' ')}`);
  await page.close();
});

test('with a yaw controller, the TVD switch is its on/off input and its gains are controls', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.check('input[name=source][value=builder]');
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'free', 'b-speed': 60, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 600, 'b-ctrl': 'yaw_rate', 'b-name': 'ctrl_test' });
  await page.click('#start-btn');
  await waitFor(page, () => document.getElementById('tvd-label') && /controller_enable/.test(document.getElementById('tvd-label').textContent), null, 'the TVD switch to drive controller_enable');
  for (const g of ['yaw_kp', 'yaw_ki']) if (!(await page.$(`#drive-controls [data-input="${g}"]`))) fail(`no control for the gain ${g}`);
  if (await page.$eval('#tvd-toggle', (b) => b.getAttribute('aria-checked')) !== 'true') fail('the controller is on in the scenario, the switch says off');
  await page.$eval('#in-steer', (r) => { r.value = '2'; r.dispatchEvent(new Event('input')); });
  // The newest yaw moment in its plot, compared with a bound (above or below).
  const ymoment = ([above, bound]) => {
    const y = window.tvsim.livePlots.find((x) => x.id === 'ymoment').u.data[1];
    const v = y.length ? Math.abs(y[y.length - 1]) : NaN;
    return above ? v > bound : v < bound;
  };
  await waitFor(page, ymoment, [true, 5], 'the controller to ask for a yaw moment in a steady turn');
  await page.click('#tvd-toggle');
  await waitFor(page, () => [...document.querySelectorAll('#event-log li[data-kind=input] .text')].some((t) => /^controller_enable = 0/.test(t.textContent)), null, 'the server\'s controller_enable input event');
  await waitFor(page, ymoment, [false, 1], 'the yaw moment to vanish with the controller off');
  await page.close();
});

test('two sessions side by side overlay in Compare with a legend', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'step_steer', 'b-amp': 1.7, 'b-tstart': 0.5, 'b-speed': 60, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 60, 'b-name': 'ab' });
  await page.selectOption('#start-speed', '2');
  await page.selectOption('#start-tvd-mode', 'open_loop');
  await page.click('#start-ab');
  await waitFor(page, () => window.tvsim.sessions.size === 2, null, 'two sessions');
  await page.click('#tab-compare');
  await waitFor(page, () => window.tvsim.cmpPlots.length === 4, null, 'four compare plots');
  // Plots draw once on screen (each channel's row has A and B, and B − A beside it).
  for (const id of ['cmp1', 'cmp2', 'cmp3', 'cmp4']) {
    await page.$eval(`.plot-box[data-plot="${id}"]`, (b) => b.scrollIntoView());
    await waitFor(page, (i) => { const p = window.tvsim.cmpPlots.find((x) => x.id === i); return p && p.u && p.u.data.slice(1).every((y) => y.filter((v) => v !== null).length > 50); }, id, `both sessions in compare plot ${id}`);
  }
  await page.$eval('#main', (m) => m.scrollIntoView());
  const legend = await page.$$eval('.plot-box[data-plot="cmp1"] .u-legend .u-series .u-label', (l) => l.map((x) => x.textContent));
  if (!legend.some((t) => /TVD on/.test(t)) || !legend.some((t) => /TVD off/.test(t))) fail(`the legend says ${legend}`);
  await waitFor(page, () => { const p = window.tvsim.cmpPlots.find((x) => x.channel === 'yaw_moment'); const on = p.u.data[1].filter((v) => v !== null), off = p.u.data[2].filter((v) => v !== null); return on.length > 100 && Math.abs(on[on.length - 1] - off[off.length - 1]) > 20; }, null, 'the TVD-on and TVD-off yaw moments to differ');
  await page.screenshot({ path: path.join(OUT, 'compare.png') });
  await page.close();
});

test('a small batch runs to completion, and its KPI table has every row', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'step_steer', 'b-amp': 1.7, 'b-tstart': 0.5, 'b-speed': 60, 'b-tvd': 10, 'b-mu': 1, 'b-name': 'batch_test' });
  await page.click('#tab-batch');
  await page.selectOption('#batch-base', 'builder');
  await page.fill('#batch-duration', '2');
  // A value the core refuses is shown at that parameter's values, a pointer that
  // names no field at the pointer.
  await page.fill('#p1-path', '/road/mu');
  await page.fill('#p1-values', '0.5, 5');
  await page.click('#batch-submit');
  await page.waitForSelector('#p1-values[aria-invalid=true] + .field-error', { timeout: 15000 });
  const ve = await page.$eval('#p1-values + .field-error', (p) => p.textContent);
  if (!/must be <= 3, got 5/.test(ve)) fail(`the values' error says "${ve}"`);
  await page.fill('#p1-path', '/road/muu');
  await page.fill('#p1-values', '0.5');
  await page.click('#batch-submit');
  await page.waitForSelector('#p1-path[aria-invalid=true] + .field-error', { timeout: 15000 });
  await page.fill('#p1-path', '/road/mu');
  await page.fill('#p1-values', '0.4:0.3:1.0');
  await page.fill('#p2-path', '/actuators/tv_brake');
  await page.fill('#p2-values', '0, 40');
  await page.click('#batch-submit');
  await waitFor(page, () => document.getElementById('batch-state').dataset.state === 'done', null, 'the batch to finish', 120000);
  const rows = await page.$$eval('#kpi-table tbody tr', (r) => r.map((x) => x.querySelector('.status').textContent));
  if (rows.length !== 6) fail(`the KPI table has ${rows.length} rows, the sweep 6 runs`);
  if (!rows.every((s) => s === 'done')) fail(`run states: ${rows}`);
  const heads = await page.$$eval('#kpi-table thead th', (h) => h.map((x) => x.textContent));
  if (!heads.includes('/road/mu') || !heads.some((h) => h.startsWith('max_yaw_rate'))) fail(`table columns: ${heads}`);
  const pts = await page.$eval('#kpi-plot', (b) => [Number(b.dataset.points), Number(b.dataset.series)]);
  if (pts[0] !== 3 || pts[1] !== 2) fail(`the KPI plot has ${pts[0]} x values and ${pts[1]} series (want 3 and 2)`);
  // Its legend is a key: each series names the KPI, its unit and its group, no "--".
  const kpi = await page.$eval('#kpi-select', (s) => s.value);
  const unit = await page.$eval('#kpi-select', (s) => (/\(([^)]*)\)$/.exec(s.selectedOptions[0].textContent) || [])[1]);
  const legend = await page.$$eval('#kpi-plot .u-legend .u-series', (r) => r.map((x) => x.textContent.trim()));
  if (!unit) fail(`the KPI ${kpi} has no unit in the selector`);
  for (const g of ['0', '40']) {
    const want = `${kpi} (${unit}), /actuators/tv_brake = ${g}`;
    if (!legend.includes(want)) fail(`the KPI plot's legend ${JSON.stringify(legend)} lacks "${want}"`);
  }
  if (legend.some((t) => t.includes('--'))) fail(`the KPI plot's legend shows "--": ${JSON.stringify(legend)}`);
  const href = await page.$eval('#batch-csv', (a) => (a.hidden ? null : a.href));
  if (!href) fail('no CSV link');
  const csv = await page.evaluate(async (u) => (await fetch(u)).text(), href);
  if (csv.trim().split('\n').length !== 7) fail(`the CSV has ${csv.trim().split('\n').length} lines`);
  await page.screenshot({ path: path.join(OUT, 'batch.png'), fullPage: true });
  await page.close();
});

test('a Sobol design over two parameters plots each one\'s first-order sensitivity', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'open', 'b-man': 'free', 'b-speed': 60, 'b-mu': 1, 'b-name': 'design_test' });
  await page.click('#tab-batch');
  await page.selectOption('#batch-base', 'builder');
  await page.fill('#batch-duration', '0.5');
  await page.selectOption('#batch-design', 'sobol');
  if (!(await page.$eval('#batch-seed', (i) => i.disabled))) fail('the seed is offered for a Sobol design, which has none');
  // A bad range is shown at that parameter's values.
  await page.fill('#p1-path', '/driver/initial_speed');
  await page.fill('#p1-values', '30..10');
  await page.fill('#p2-path', '/road/mu');
  await page.fill('#p2-values', '0.3..1.0 log');
  await page.click('#batch-submit');
  await page.waitForSelector('#p1-values[aria-invalid=true] + .field-error', { timeout: 15000 });
  await page.fill('#p1-values', '10..30');
  await page.fill('#batch-samples', '32');
  await page.click('#batch-submit');
  await waitFor(page, () => document.getElementById('batch-state').dataset.state === 'done', null, 'the design batch to finish', 180000);
  const rows = await page.$$eval('#kpi-table tbody tr', (r) => r.length);
  if (rows !== 32) fail(`the KPI table has ${rows} rows, the design 32 runs`);
  await page.selectOption('#kpi-select', 'final_speed');
  await waitFor(page, () => document.getElementById('sens-plot').dataset.bars === '2', null, 'the sensitivity bars', 30000);
  const bars = await page.$$eval('#sens-plot rect', (r) => r.map((x) => [x.dataset.path, Number(x.dataset.value)]));
  const speed = bars.find((b) => b[0] === '/driver/initial_speed');
  if (!speed || !(speed[1] > 0.5)) fail(`the initial speed's effect on final_speed is ${speed && speed[1]}`);
  await page.screenshot({ path: path.join(OUT, 'design.png'), fullPage: true });
  await page.close();
});

// ------------------------------------------------------------------ issue 14: what misled

const liveReady = (page) => waitFor(page, () => document.querySelector('#ro-yaw_rate') && !Number.isNaN(Number(document.querySelector('#ro-yaw_rate').dataset.value)), null, 'the yaw-rate readout');
const kpiCells = (page, kpi) => page.$$eval(`#kpi-table tbody td[data-kpi="${kpi}"]`, (c) => c.map((x) => ({ text: x.textContent, title: x.title })));

test('a scenario without mode reads as vehicle; Batch defaults to the scenario in view and its own duration; an uncomputed KPI is "not evaluated"', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.selectOption('#bundled-select', 'fmvss126_sine_with_dwell');
  const desc = await page.$eval('#bundled-desc', (p) => p.textContent);
  if (/undefined/.test(desc) || !/\(vehicle, 6 s\)$/.test(desc)) fail(`the description ends "${desc.slice(-40)}"`);
  await page.selectOption('#start-speed', '4');
  await page.click('#start-btn');
  await liveReady(page);
  await page.click('#tab-batch');
  if (await page.$eval('#batch-base', (s) => s.value) !== 'view') fail('the batch base is not the scenario in view');
  if (await page.$eval('#batch-duration', (i) => i.value) !== '') fail('the duration per run is not empty (the scenario\'s own)');
  await waitFor(page, () => /fmvss126_sine_with_dwell/.test(document.getElementById('batch-base-desc').dataset.base || ''), null, 'the base to be the started scenario');
  if (await page.$eval('#batch-base-desc', (p) => p.dataset.duration) !== '6') fail(`the base's own duration is "${await page.$eval('#batch-base-desc', (p) => p.textContent)}"`);
  await page.fill('#p1-path', '/road/mu');
  await page.fill('#p1-values', '1');
  await page.fill('#p2-path', '');
  await page.fill('#p2-values', '');
  // Its own 6 s: the yaw-rate ratios and the verdict are computed.
  await page.click('#batch-submit');
  await waitFor(page, () => document.getElementById('batch-state').dataset.state === 'done', null, 'the batch to finish', 120000);
  const dur = await kpiCells(page, 'duration');
  if (dur.length !== 1 || Number(dur[0].text) !== 6) fail(`the run lasted ${JSON.stringify(dur)}, not the scenario's 6 s`);
  const ratio = await kpiCells(page, 'swd_yaw_rate_ratio_1s');
  if (!Number.isFinite(Number(ratio[0].text))) fail(`swd_yaw_rate_ratio_1s over 6 s is ${JSON.stringify(ratio)}`);
  const verdict = await kpiCells(page, 'swd_pass');
  if (!/^(pass|fail)$/.test(verdict[0].text)) fail(`swd_pass over 6 s reads ${JSON.stringify(verdict)}`);
  // The KPI table is in the page's units: deg/s, then rad/s when switched to SI.
  const yawHead = () => page.$$eval('#kpi-table thead th', (h) => h.map((x) => x.textContent).find((t) => t.startsWith('max_yaw_rate')));
  if (!/\[deg\/s\]/.test(await yawHead())) fail(`the KPI table says ${await yawHead()}`);
  const degs = Number((await kpiCells(page, 'max_yaw_rate'))[0].text);
  await page.selectOption('#unit-system', 'si');
  await waitFor(page, () => /\[rad\/s\]/.test([...document.querySelectorAll('#kpi-table thead th')].map((x) => x.textContent).join()), null, 'the KPI table in SI');
  const rads = Number((await kpiCells(page, 'max_yaw_rate'))[0].text);
  if (!(Math.abs(rads * 180 / Math.PI - degs) < 0.01 * Math.abs(degs))) fail(`max_yaw_rate ${degs} deg/s is ${rads} rad/s in SI`);
  await page.selectOption('#unit-system', 'engineering');
  // Cut to 3 s, the ratios cannot be computed: "not evaluated" with why, not a failure.
  await page.fill('#batch-duration', '3');
  await page.click('#batch-submit');
  await waitFor(page, () => document.getElementById('batch-state').dataset.state === 'done' && document.querySelector('#kpi-table td[data-kpi="duration"]') && document.querySelector('#kpi-table td[data-kpi="duration"]').textContent === '3', null, 'the 3 s batch to finish', 120000);
  const cut = await kpiCells(page, 'swd_yaw_rate_ratio_1s');
  const pass = await kpiCells(page, 'swd_pass');
  if (cut[0].text !== 'not evaluated' || !cut[0].title) fail(`swd_yaw_rate_ratio_1s over 3 s reads ${JSON.stringify(cut)}`);
  if (pass[0].text !== 'not evaluated' || !/swd_yaw_rate_ratio|before COS/.test(pass[0].title)) fail(`swd_pass over 3 s reads ${JSON.stringify(pass)}`);
  await page.close();
});

test('"TVD on" is the yaw controller; the open-loop command is an explicit, labelled choice whose readout matches its input', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'free', 'b-speed': 60, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 600, 'b-ctrl': 'off', 'b-name': 'tvd_meaning' });
  if (await page.$eval('#start-tvd-mode', (s) => s.value) !== 'controller') fail('"TVD on" does not mean the controller by default');
  await page.click('#start-ab');
  await waitFor(page, () => window.tvsim.sessions.size === 2, null, 'two sessions');
  const docs = await page.evaluate(() => [...window.tvsim.sessions.values()].map((s) => [s.label, s.doc.controller, s.inputs.includes('controller_enable')]));
  const on = docs.find((d) => /TVD on$/.test(d[0])), offd = docs.find((d) => /TVD off$/.test(d[0]));
  if (!on || !offd || JSON.stringify(on[1]) !== '{"mode":"yaw_rate","enabled":true}' || JSON.stringify(offd[1]) !== '{"mode":"yaw_rate","enabled":false}' || !on[2]) fail(`the two runs: ${JSON.stringify(docs)}`);
  await waitFor(page, () => /yaw controller \(controller_enable\)/.test((document.getElementById('tvd-label') || {}).textContent || ''), null, 'the switch to name the yaw controller');
  for (let n = 2; n > 0; n--) {
    await page.click('.sess-chip button[aria-label^="Close"]');
    await waitFor(page, (k) => window.tvsim.sessions.size === k - 1, n, 'a session to close');
  }
  // One session with no controller: the switch says what it is, and the readout
  // of the TV brake reads as its command (+30 N·m, not -30).
  await page.click('#tab-start');
  await page.click('#start-btn');
  await liveReady(page);
  await waitFor(page, () => !!document.getElementById('tvd-label'), null, 'the TVD switch of the new session');
  const lbl = await page.$eval('#tvd-label', (l) => l.textContent);
  if (!/^Open-loop TVD command \(tv_brake\), no controller$/.test(lbl) || !(await page.$('#tvd-note'))) fail(`the switch of a session without a controller says "${lbl}"`);
  const amount = Number(await page.$eval('#tvd-amount', (i) => i.value));
  await page.click('#tvd-toggle');
  await waitFor(page, (a) => Math.abs(Number(document.getElementById('ro-brake_tv').dataset.value) - a) < 0.5, amount, `the TV brake readout to read +${amount} N·m like its input`);
  await page.close();
});

test('a finished session takes no keys or switches, says it ended and offers Reset', async ({ ctx, base }) => {
  const page = await openPage(ctx, base, {
    beforeLoad: (p) => p.addInitScript(() => {
      window.__sent = [];
      const send = WebSocket.prototype.send;
      WebSocket.prototype.send = function (data) { window.__sent.push(String(data)); return send.call(this, data); };
    }),
  });
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'free', 'b-speed': 60, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 1, 'b-ctrl': 'off', 'b-name': 'short' });
  await page.selectOption('#start-speed', '4');
  await page.click('#start-btn');
  await waitFor(page, () => window.tvsim.focus && window.tvsim.focus.state === 'finished', null, 'the session to finish');
  await waitFor(page, () => !document.getElementById('drive-ended').hidden, null, 'the notice that it ended');
  const text = await page.$eval('#drive-ended-text', (p) => p.textContent);
  if (!/ended at its duration, t = 1 s/.test(text)) fail(`the notice says "${text}"`);
  for (const id of ['#in-steer', '#tvd-toggle', '#tvd-amount']) if (!(await page.$eval(id, (e) => e.disabled))) fail(`${id} is still enabled`);
  const before = await page.evaluate(() => [window.__sent.length, window.tvsim.focus.events.length]);
  await page.focus('#drive-pad');
  for (const k of ['ArrowLeft', 'ArrowUp', 't', 'b']) await page.keyboard.press(k);
  const after = await page.evaluate(() => [window.__sent.filter((m) => /"type":"control"/.test(m)).length, window.tvsim.focus.events.length, window.tvsim.drivePending()]);
  if (after[1] !== before[1] || after[2] !== 0) fail(`keys on a finished session were taken: ${after[1] - before[1]} new log entries, ${after[2]} controls pending`);
  // The reset session runs again (and, 1 s long at 4x, soon ends again: watch for
  // the moment its controls come back rather than for a state that may be gone).
  await page.evaluate(() => {
    window.__reenabled = false;
    const check = () => { const st = document.getElementById('in-steer'); if (document.getElementById('drive-ended').hidden && st && !st.disabled) window.__reenabled = true; };
    new MutationObserver(check).observe(document.getElementById('view-live'), { subtree: true, attributes: true, childList: true });
  });
  await page.click('#drive-ended-reset');
  await waitFor(page, () => window.__reenabled && window.tvsim.focus.epoch >= 1, null, 'the reset session to take driving again');
  if (after[0] !== 0) fail(`control messages were sent to the finished session: ${after[0]}`);
  await page.close();
});

test('the steering slider follows the scenario\'s steer; controller inputs start at created.input_info', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'step_steer', 'b-amp': 1.4, 'b-tstart': 0.2, 'b-speed': 60, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 600, 'b-ctrl': 'yaw_rate', 'b-name': 'follow' });
  await page.click('#start-btn');
  await liveReady(page);
  await waitFor(page, () => /^scenario's 1\.40 deg$/.test(document.getElementById('in-steer-out').textContent), null, 'the steering slider to show the scenario\'s 1.40 deg');
  const info = await page.evaluate(() => window.tvsim.focus.inputInfo.find((i) => i.name === 'yaw_kp'));
  const kp = await page.$eval('#in-yaw_kp', (i) => [Number(i.value), Number(i.min), Number(i.max), document.getElementById('in-yaw_kp-out').textContent]);
  if (kp[0] !== info.value || kp[1] !== info.min || kp[2] !== info.max || /scenario/.test(kp[3])) fail(`the yaw_kp control shows ${JSON.stringify(kp)}; input_info says ${JSON.stringify(info)}`);
  await page.close();
});

test('key presses coalesce into one log line and one plot marker a burst', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'free', 'b-speed': 60, 'b-tvd': 0, 'b-mu': 1, 'b-duration': 600, 'b-ctrl': 'off', 'b-name': 'keys' });
  await page.click('#start-btn');
  await liveReady(page);
  const marks0 = await page.evaluate(() => window.tvsim.focus.markers.length);
  await page.focus('#drive-pad');
  for (let i = 0; i < 10; i++) await page.keyboard.press('ArrowLeft');
  // 10 × 0.25 deg = 2.5 deg: the server's input event for the last press.
  await waitFor(page, () => [...document.querySelectorAll('#event-log li[data-kind=input] .text')].some((t) => /^steer = 0\.0436332/.test(t.textContent)), null, 'the last steer input in the log');
  const lines = await page.$$eval('#event-log li[data-kind=input] .text', (l) => l.map((x) => x.textContent).filter((t) => /^steer = /.test(t)));
  const marks = await page.evaluate(() => window.tvsim.focus.markers.length);
  if (lines.length !== 1) fail(`ten presses logged ${lines.length} lines: ${lines.join(' | ')}`);
  if (marks - marks0 !== 1) fail(`ten presses drew ${marks - marks0} markers`);
  await page.close();
});

test('each manoeuvre is offered once; the split plot\'s axis is named; the power legend is grouped; SI units switch the live view', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  const presets = await page.evaluate(async () => (await (await fetch('/api/v1/presets')).json()).manoeuvres);
  const opts = await page.$$eval('#b-man option', (o) => o.map((x) => [x.value, x.textContent, x.disabled]));
  const labels = opts.map((o) => o[1].toLowerCase().replace(/\(.*?\)/g, '').replace(/[^a-z]/g, ''));
  if (new Set(labels).size !== labels.length) fail(`a manoeuvre is listed twice: ${opts.map((o) => o[1]).join(' | ')}`);
  if (opts.some((o) => o[2])) fail('a manoeuvre is listed but disabled');
  for (const k of Object.keys(presets || {})) if (!opts.some((o) => o[0] === k)) fail(`the core's manoeuvre ${k} is not offered`);
  await page.click('#start-btn');
  await liveReady(page);
  // uPlot draws axis labels on the canvas: read them from the plot, and measure the
  // y label in its font against the plot's height (a longer one is clipped).
  await page.$eval('.plot-box[data-plot="split"]', (b) => b.scrollIntoView());
  await waitFor(page, () => { const p = window.tvsim.livePlots.find((x) => x.id === 'split'); return p && p.u && p.u.data[0].length > 0; }, null, 'the split plot to draw');
  const split = await page.evaluate(() => {
    const u = window.tvsim.livePlots.find((x) => x.id === 'split').u;
    const y = u.axes[1];
    u.ctx.font = Array.isArray(y.labelFont) ? y.labelFont[0] : y.labelFont;
    return { labels: u.axes.map((a) => a.label || ''), width: u.ctx.measureText(y.label || '').width, height: u.bbox.height };
  });
  if (split.labels.some((t) => t.trim() === '–' || t.trim() === '-' || !t.trim())) fail(`the split plot's axis labels are ${JSON.stringify(split.labels)}`);
  if (!(split.width <= split.height)) fail(`the split plot's y label "${split.labels[1]}" is ${split.width} px long, the plot ${split.height} px high: it is clipped`);
  const legend = await page.$$eval('.plot-box[data-plot="power"] .u-legend .u-series', (s) => s.length - 1);
  if (legend > 7) fail(`the power plot's legend has ${legend} entries`);
  const all = await page.evaluate(() => window.tvsim.livePlots.flatMap((p) => p.names || []));
  for (const ch of ['power_drive', 'power_loss', 'power_tire_slip', 'energy']) if (!all.includes(ch)) fail(`${ch} is in no live plot`);
  const roUnit = () => page.$eval('#ro-yaw_rate .u', (u) => u.textContent);
  if (await roUnit() !== 'deg/s') fail(`the yaw-rate readout is in ${await roUnit()}`);
  await page.selectOption('#unit-system', 'si');
  await waitFor(page, () => document.querySelector('#ro-yaw_rate .u') && document.querySelector('#ro-yaw_rate .u').textContent === 'rad/s', null, 'the readout in rad/s');
  const yawLabels = await page.$$eval('.plot-box[data-plot="yaw"] .u-legend .u-series .u-label', (l) => l.map((x) => x.textContent));
  if (!yawLabels.some((t) => /rad\/s/.test(t))) fail(`the yaw plot's legend in SI: ${yawLabels}`);
  if (!/ rad$/.test(await page.$eval('#in-steer-out', (o) => o.textContent))) fail(`the steering slider in SI says ${await page.$eval('#in-steer-out', (o) => o.textContent)}`);
  await page.selectOption('#unit-system', 'engineering');
  await page.close();
});

// ------------------------------------------------------------------ issue 12: the editor and the schema

test('the JSON editor checks the schema before sending, marks every error at its line, and completes names and values', async ({ ctx, base }) => {
  const page = await openPage(ctx, base, {
    beforeLoad: (p) => p.addInitScript(() => {
      window.__sent = [];
      const send = WebSocket.prototype.send;
      WebSocket.prototype.send = function (data) { window.__sent.push(String(data)); return send.call(this, data); };
    }),
  });
  const posts = [];
  page.on('request', (r) => { if (r.method() === 'POST') posts.push(r.url()); });
  await waitFor(page, () => window.tvsim.schema && window.tvsim.schema.$defs, null, 'the scenario schema');
  await page.check('input[name=source][value=json]');
  // The editor fills itself from the bundled scenario (a fetch): wait until it is settled.
  await waitFor(page, () => document.getElementById('src-json').dataset.filled === '1', null, 'the editor to settle');
  const doc = { name: 'two_errors', duration: 5, vehicle: 'toyota_new_ev', road: { muu: 0.8 }, driveline: { mechanism: 'ntu', axle: 'rear', params: { r: 0.032, r3: -0.01 } } };
  const text = JSON.stringify(doc, null, 2);
  const lines = text.split('\n');
  await page.fill('#json-editor', text);
  await page.click('#start-btn');
  await page.waitForSelector('.hl-msg[data-path="/road/muu"]', { timeout: 90000 });
  const msgs = await page.$$eval('.hl-msg', (m) => m.map((x) => [x.dataset.path, Number(x.dataset.line), x.textContent]));
  const muu = msgs.find((m) => m[0] === '/road/muu'), r3 = msgs.find((m) => m[0] === '/driveline/params/r3');
  if (!muu || muu[1] !== lines.findIndex((l) => l.includes('"muu"')) || !/unknown field 'muu' \(did you mean 'mu'\?\)/.test(muu[2])) fail(`the unknown field: ${JSON.stringify(muu)}`);
  if (!r3 || r3[1] !== lines.findIndex((l) => l.includes('"r3"')) || !/must be > 0, got -0\.01/.test(r3[2])) fail(`the bad value: ${JSON.stringify(r3)}`);
  if (await page.$$eval('#json-gutter .bad', (g) => g.length) !== 2) fail('the gutter does not mark both lines');
  const status = await page.$eval('#json-status', (p) => p.textContent);
  if (!/^Not sent: 2 problems/.test(status)) fail(`the status says "${status}"`);
  const creates = await page.evaluate(() => window.__sent.filter((m) => /"type":"create"/.test(m)).length);
  if (creates || posts.length) fail(`a document the schema refuses was sent: ${creates} creates, POSTs ${posts}`);
  // As you type: fixing the field clears its mark (no click needed).
  await page.fill('#json-editor', text.replace('"muu"', '"mu"').replace('-0.01', '0.04'));
  await waitFor(page, () => document.getElementById('json-status').textContent === 'Valid against the scenario schema.' && !document.querySelector('.hl-msg'), null, 'the schema check to pass as typed');
  // Completion of a field name: typing after the opening quote offers the schema's fields.
  await page.fill('#json-editor', '{\n  "duration": 5,\n  "road": {\n    ');
  await page.$eval('#json-editor', (t) => { t.focus(); t.setSelectionRange(t.value.length, t.value.length); });
  await page.keyboard.type('"m');
  await page.waitForSelector('#json-complete:not([hidden]) li[data-value="mu"]', { timeout: 15000 });
  if (await page.$eval('#json-editor', (t) => t.getAttribute('aria-expanded')) !== 'true') fail('the editor does not say its list is open');
  await page.screenshot({ path: path.join(OUT, 'editor-complete.png') });
  await page.keyboard.press('Enter');
  const after = await page.$eval('#json-editor', (t) => t.value);
  if (!after.endsWith('"mu": ')) fail(`accepting "mu" left "${after.slice(-20)}"`);
  // Completion of a value: the mechanism's names at Ctrl+Space.
  await page.fill('#json-editor', '{\n  "driveline": {\n    "mechanism": ');
  await page.$eval('#json-editor', (t) => { t.focus(); t.setSelectionRange(t.value.length, t.value.length); });
  await page.keyboard.press('Control+Space');
  await page.waitForSelector('#json-complete:not([hidden]) li[data-value="\\"ntu\\""]', { timeout: 15000 });
  const values = await page.$$eval('#json-complete li', (l) => l.map((x) => x.dataset.value));
  for (const m of ['"open"', '"ntu"', '"in_wheel"']) if (!values.includes(m)) fail(`the mechanism completion offers ${values}`);
  while ((await page.$eval('#json-complete li[aria-selected=true]', (l) => l.dataset.value)) !== '"ntu"') await page.keyboard.press('ArrowDown');
  await page.keyboard.press('Enter');
  if (!(await page.$eval('#json-editor', (t) => t.value)).endsWith('"mechanism": "ntu"')) fail('accepting "ntu" did not write it');
  await page.close();
});

test('the bundled document arriving after the user typed in the editor does not replace their text', async ({ ctx, base }) => {
  // The editor fills from the bundled scenario over the network; hold that answer
  // until the user has typed, as a slow server or network would.
  let release, asked;
  const gate = new Promise((r) => { release = r; });
  const hit = new Promise((r) => { asked = r; });
  const page = await openPage(ctx, base, {
    beforeLoad: (p) => p.route(/\/api\/v1\/scenarios\/[^/?]+$/, async (route) => { asked(); await gate; await route.continue(); }),
  });
  await page.selectOption('#bundled-select', 'ntu_vehicle_brake');
  await page.check('input[name=source][value=json]');
  await new Promise((resolve, reject) => { // a generous bound, cleared as soon as the request comes
    const t = setTimeout(() => reject(new Error('the editor did not ask for the bundled document')), 90000);
    hit.then(() => { clearTimeout(t); resolve(); });
  });
  const mine = JSON.stringify({ name: 'mine', duration: 5, road: { muu: 0.8 } }, null, 2);
  await page.fill('#json-editor', mine);
  release();
  await waitFor(page, (m) => document.getElementById('src-json').dataset.filled === '1' || document.getElementById('json-editor').value !== m, mine, 'the editor to settle');
  const now = await page.$eval('#json-editor', (t) => t.value);
  if (now !== mine) fail(`the late bundled document replaced the user's text: it starts ${JSON.stringify(now.slice(0, 60))}`);
  if (!(await page.isChecked('input[name=source][value=json]'))) fail('the source choice was reset');
  await page.click('#start-btn');
  await page.waitForSelector('.hl-msg[data-path="/road/muu"]', { timeout: 90000 });
  if (await page.$eval('#tab-live', (t) => t.getAttribute('aria-selected')) === 'true') fail('Start sent something other than the editor\'s document');
  await page.close();
});

test('the layout fits laptop and wide screens without horizontal scrolling', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.click('#start-btn');
  await waitFor(page, () => document.getElementById('tab-live').getAttribute('aria-selected') === 'true', null, 'the Live view');
  for (const [w, h] of [[1280, 800], [2560, 1300]]) {
    await page.setViewportSize({ width: w, height: h });
    await waitFor(page, (ww) => window.innerWidth === ww, w, 'the resize');
    await waitFor(page, () => Number(document.querySelector('.plot-box[data-plot="yaw"]').dataset.points) > 0, null, 'data');
    const over = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
    if (over > 0) fail(`at ${w} px the page scrolls sideways by ${over} px`);
    const plotW = await page.$eval('.plot-box[data-plot="yaw"] canvas', (c) => c.getBoundingClientRect().width);
    if (plotW < 300) fail(`at ${w} px the yaw plot is ${plotW} px wide`);
    await page.screenshot({ path: path.join(OUT, `live-${w}.png`) });
  }
  // Every form control has a label (accessible name).
  const unlabeled = await page.evaluate(() => [...document.querySelectorAll('input, select, textarea, button')].filter((e) => {
    if (e.type === 'hidden' || e.closest('[hidden]')) return false;
    const id = e.id;
    const byFor = id && document.querySelector(`label[for="${id}"]`);
    return !(byFor || e.closest('label') || e.getAttribute('aria-label') || e.getAttribute('aria-labelledby') || (e.tagName === 'BUTTON' && e.textContent.trim()));
  }).map((e) => e.id || e.outerHTML.slice(0, 60)));
  if (unlabeled.length) fail(`controls without a label: ${unlabeled.join(', ')}`);
  await page.close();
});

// Console errors: lib.mjs fails the test during which one appeared.

runTests(tests, { acceptDownloads: true });
