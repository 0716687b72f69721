#!/usr/bin/env node
// Browser tests of the dashboard's Compare view, plot export and persisted layout
// (web/js/compare.js, plots.js, layout): playwright-core drives Debian's chromium
// against the real `tvsim serve` (tests/browser/lib.mjs).
//
//   node compare.test.mjs --tvsim build/server/tvsim --source . --out build/screenshots [--only REGEX]

import fs from 'node:fs';
import path from 'node:path';
import { runTests, openPage, useBuilder, waitFor, fail, TIME_SCALE, OUT } from './lib.mjs';

const tests = [];
const test = (name, fn) => tests.push({ name, fn });

// Two finished runs that differ only in the TVD brake command.
async function twoRuns(page) {
  const common = { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'step_steer', 'b-amp': 1.7, 'b-tstart': 0.5, 'b-speed': 60, 'b-mu': 1, 'b-duration': 3 };
  await useBuilder(page, { ...common, 'b-tvd': 0, 'b-name': 'run_a' });
  await page.selectOption('#start-speed', '4');
  await page.click('#start-btn');
  await waitFor(page, () => window.tvsim.sessions.size === 1, null, 'the first session');
  await page.click('#tab-start');
  await useBuilder(page, { 'b-tvd': 30, 'b-name': 'run_b' });
  await page.click('#start-btn');
  await waitFor(page, () => window.tvsim.sessions.size === 2, null, 'the second session');
  await waitFor(page, () => [...window.tvsim.sessions.values()].every((s) => s.state === 'finished'), null, 'both runs to finish');
}

test('Compare: B − A on A\'s times, and the core\'s KPIs side by side with the change', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  // The server's real KPIs, with three made-up ones added on the way to the page,
  // to see how the table shows a KPI that is 0 in A, null, and not evaluated.
  await page.route('**/api/v1/runs', async (route) => {
    const body = JSON.parse(route.request().postData());
    const res = await route.fetch();
    const j = await res.json();
    const isA = body.scenario.name === 'run_a';
    j.kpis.zz_zero_in_a = { value: isA ? 0 : 5, unit: 'N*m' };
    j.kpis.zz_null = isA ? null : { value: 2, unit: 's' };
    j.kpis.zz_skipped = { value: null, unit: '1', not_evaluated: 'needs a sine with dwell manoeuvre' };
    await route.fulfill({ response: res, json: j });
  });
  await twoRuns(page);
  await page.click('#tab-compare');
  await waitFor(page, () => document.querySelector('.plot-box[data-plot="cmpd3"]'), null, 'the difference plots');
  await page.$eval('.plot-box[data-plot="cmpd3"]', (b) => b.scrollIntoView());
  const labels = await page.evaluate(() => [document.getElementById('cmp-a'), document.getElementById('cmp-b')].map((s) => s.selectedOptions[0].textContent));
  if (!/run_a/.test(labels[0]) || !/run_b/.test(labels[1])) fail(`A and B default to ${labels}`);
  // The difference plot of the yaw moment: B − A at A's sample times, B
  // interpolated between its own samples; checked against both stores here.
  await waitFor(page, () => { const p = window.tvsim.cmpDiffPlots.find((x) => x.channel === 'yaw_moment'); return p && p.u && p.u.data[0].length > 100; }, null, 'the yaw-moment difference plot to draw');
  const check = await page.evaluate(() => {
    const p = window.tvsim.cmpDiffPlots.find((x) => x.channel === 'yaw_moment');
    const [x, d] = p.u.data;
    const ta = p.a.store.col('t'), ya = p.a.store.col('yaw_moment');
    const tb = p.b.store.col('t'), yb = p.b.store.col('yaw_moment');
    let worst = 0, big = 0, checked = 0, onA = true;
    for (let i = 0; i < x.length; i += 7) {
      const ia = ta.indexOf(x[i]);
      if (ia < 0) { onA = false; continue; }
      if (x[i] < tb[0] || x[i] > tb[tb.length - 1]) { if (d[i] !== null) worst = Infinity; continue; }
      let j = 0;
      while (j < tb.length - 2 && tb[j + 1] < x[i]) j++;
      const b = yb[j] + (x[i] - tb[j]) / (tb[j + 1] - tb[j]) * (yb[j + 1] - yb[j]);
      worst = Math.max(worst, Math.abs(d[i] - (b - ya[ia])));
      big = Math.max(big, Math.abs(d[i]));
      checked++;
    }
    const legend = [...document.querySelectorAll('.plot-box[data-plot="cmp3"] .u-legend .u-series .u-label')].map((e) => e.textContent);
    return { worst, big, checked, onA, legend, note: !document.getElementById('cmp-note').hidden && document.getElementById('cmp-note').textContent };
  });
  if (!check.onA) fail('the difference plot\'s times are not A\'s sample times');
  if (!(check.checked > 10) || !(check.worst < 1e-9)) fail(`B − A differs from the stores' by ${check.worst} N·m over ${check.checked} points`);
  if (!(check.big > 10)) fail(`the TVD brake command changes the yaw moment by only ${check.big} N·m`);
  if (!check.legend.some((t) => /^A: run_a/.test(t)) || !check.legend.some((t) => /^B: run_b/.test(t))) fail(`the overlay's legend says ${check.legend}`);
  if (!/interpolated/.test(check.note || '')) fail('the page does not say how B is brought onto A\'s times');
  // KPIs: the core's, for each run's replay up to its last sample.
  await waitFor(page, () => document.getElementById('cmp-kpi-state').dataset.state === 'done', null, 'the KPIs of A and B');
  const k = await page.evaluate(() => {
    const rows = Object.fromEntries([...document.querySelectorAll('#cmp-kpi-table tbody tr')].map((tr) => [tr.dataset.kpi, {
      a: tr.querySelector('td.a').textContent, b: tr.querySelector('td.b').textContent, delta: tr.querySelector('td.delta').textContent,
      percent: tr.querySelector('td.percent').textContent, pv: tr.dataset.percent, titleB: tr.querySelector('td.b').title, titleA: tr.querySelector('td.a').title, unit: tr.querySelector('td.unit').textContent }]));
    const { a, b } = window.tvsim.cmpKpis;
    const s = [...window.tvsim.sessions.values()];
    const yr = s.map((x) => Math.max(...Array.from(x.store.col('yaw_rate'), Math.abs)));
    return { rows, ka: a.kpis, kb: b.kpis, tEnd: [a.tEnd, b.tEnd], yr, head: [...document.querySelectorAll('#cmp-kpi-table thead th')].map((e) => e.textContent) };
  });
  if (!/run_a/.test(k.head[2]) || !/run_b/.test(k.head[3])) fail(`the KPI table's columns are ${k.head}`);
  const m = k.rows.max_yaw_rate;
  if (!m) fail(`no max_yaw_rate row: ${Object.keys(k.rows)}`);
  const want = (k.kb.max_yaw_rate.value - k.ka.max_yaw_rate.value) / Math.abs(k.ka.max_yaw_rate.value) * 100;
  if (Math.abs(Number(m.pv) - want) > 1e-9 * Math.abs(want) + 1e-12) fail(`max_yaw_rate change ${m.pv} %, want ${want} %`);
  if (m.unit !== 'deg/s') fail(`max_yaw_rate is shown in ${m.unit}`);
  // The KPIs are of these runs: their peak yaw rate is the streamed one's.
  for (const [i, kv] of [k.ka, k.kb].entries()) {
    const rel = Math.abs(kv.max_yaw_rate.value - k.yr[i]) / k.yr[i];
    if (!(rel < 0.02)) fail(`run ${i}: KPI max_yaw_rate ${kv.max_yaw_rate.value} rad/s, the streamed samples peak at ${k.yr[i]} rad/s`);
  }
  if (Math.abs(k.ka.duration.value - k.tEnd[0]) > 1e-6) fail(`A's KPIs cover ${k.ka.duration.value} s, its samples ${k.tEnd[0]} s`);
  const z = k.rows.zz_zero_in_a;
  if (!z || z.percent !== 'A is 0' || z.delta !== '+5') fail(`a KPI that is 0 in A shows ${JSON.stringify(z)}`);
  const n = k.rows.zz_null;
  if (!n || n.a !== 'not evaluated' || n.b !== '2' || n.percent !== '–') fail(`a null KPI shows ${JSON.stringify(n)}`);
  const sk = k.rows.zz_skipped;
  if (!sk || sk.a !== 'not evaluated' || sk.b !== 'not evaluated' || !/sine with dwell/.test(sk.titleB)) fail(`a KPI not evaluated shows ${JSON.stringify(sk)}`);
  // Swapping A and B flips the difference.
  const before = await page.evaluate(() => window.tvsim.cmpKpis.rows.find((r) => r.name === 'max_yaw_rate').deltaValue);
  await page.click('#cmp-swap');
  await waitFor(page, (d) => { const r = window.tvsim.cmpKpis.rows.find((x) => x.name === 'max_yaw_rate'); return r && Math.abs(r.deltaValue + d) < 1e-9 * Math.abs(d) + 1e-12; }, before, 'the KPI change to flip with A ⇄ B');
  await page.click('#cmp-swap');
  for (const w of [1280, 1920]) {
    await page.setViewportSize({ width: w, height: 1100 });
    for (const p of await page.$$('.plot-box[data-plot^="cmp"]')) {
      await p.scrollIntoViewIfNeeded();
      await waitFor(page, (id) => { const b = document.querySelector(`.plot-box[data-plot="${id}"]`); return Number(b.dataset.drawn) > 0; }, await p.getAttribute('data-plot'), 'each plot after the resize');
    }
    await page.$eval('#main', (e) => e.scrollIntoView());
    await page.screenshot({ path: path.join(OUT, `compare-${w}.png`), fullPage: true });
  }
  await page.close();
});

// Saves a plot through its button; returns the file's name and bytes.
async function save(page, box, kind) {
  const [dl] = await Promise.all([page.waitForEvent('download', { timeout: 60000 * TIME_SCALE }), page.click(`${box} .plot-save-${kind}`)]);
  const bytes = fs.readFileSync(await dl.path());
  fs.writeFileSync(path.join(OUT, `export-${dl.suggestedFilename()}`), bytes); // to look at
  return { name: dl.suggestedFilename(), bytes };
}

// The SVG parsed by the browser's XML parser: its size, series paths, points and texts.
const parseSVG = (page, text) => page.evaluate((t) => {
  const d = new DOMParser().parseFromString(t, 'image/svg+xml');
  if (d.querySelector('parsererror')) return { error: d.querySelector('parsererror').textContent };
  const svg = d.documentElement;
  return {
    root: svg.localName, width: Number(svg.getAttribute('width')), height: Number(svg.getAttribute('height')),
    paths: [...d.querySelectorAll('path.series')].map((p) => ({ label: p.dataset.label, stroke: p.getAttribute('stroke'), moves: (p.getAttribute('d').match(/[ML]/g) || []).length })),
    points: [...d.querySelectorAll('g.points')].map((g) => g.querySelectorAll('circle').length),
    texts: [...d.querySelectorAll('text')].map((x) => x.textContent),
    rects: d.querySelectorAll('rect').length,
  };
}, text);

// The PNG as the browser decodes it: its size and how much of it is not white.
async function decodePNG(page, bytes) {
  if (bytes.subarray(1, 4).toString() !== 'PNG') fail('not a PNG file');
  return page.evaluate(async (b64) => {
    const img = new Image();
    img.src = `data:image/png;base64,${b64}`;
    await img.decode();
    const c = document.createElement('canvas');
    c.width = img.naturalWidth; c.height = img.naturalHeight;
    const ctx = c.getContext('2d');
    ctx.drawImage(img, 0, 0);
    const px = ctx.getImageData(0, 0, c.width, c.height).data;
    let ink = 0;
    for (let i = 0; i < px.length; i += 4) if (px[i] < 200 || px[i + 1] < 200 || px[i + 2] < 200) ink++;
    return { width: img.naturalWidth, height: img.naturalHeight, ink: ink / (px.length / 4) };
  }, bytes.toString('base64'));
}

async function checkExport(page, box, { series, labels, points }) {
  const svgFile = await save(page, box, 'svg');
  if (!/\.svg$/.test(svgFile.name)) fail(`${box}: the SVG is saved as ${svgFile.name}`);
  const svg = await parseSVG(page, svgFile.bytes.toString('utf8'));
  if (svg.error || svg.root !== 'svg') fail(`${box}: the SVG does not parse: ${svg.error || svg.root}`);
  if (series !== undefined) {
    if (svg.paths.length !== series.length) fail(`${box}: ${svg.paths.length} series paths, want ${series.length}: ${JSON.stringify(svg.paths)}`);
    for (const [i, want] of series.entries()) {
      const p = svg.paths[i];
      if (!p.label.startsWith(want) || !(p.moves > 10)) fail(`${box}: series ${i} is ${JSON.stringify(p)}, want "${want}…" with its points`);
    }
  }
  if (points !== undefined && JSON.stringify(svg.points) !== JSON.stringify(points)) fail(`${box}: point groups ${svg.points}, want ${points}`);
  for (const l of labels) if (!svg.texts.some((t) => t.includes(l))) fail(`${box}: the SVG has no text "${l}": ${svg.texts.join(' | ')}`);
  const pngFile = await save(page, box, 'png');
  if (!/\.png$/.test(pngFile.name)) fail(`${box}: the PNG is saved as ${pngFile.name}`);
  const png = await decodePNG(page, pngFile.bytes);
  if (png.width !== svg.width * 2 || png.height !== svg.height * 2) fail(`${box}: the PNG is ${png.width}×${png.height}, want twice the SVG's ${svg.width}×${svg.height}`);
  if (!(png.ink > 0.005)) fail(`${box}: the PNG is blank (${png.ink} of it drawn)`);
  return { svg, png, names: [svgFile.name, pngFile.name] };
}

test('every plot saves as PNG and SVG: live, compare and batch', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.selectOption('#bundled-select', 'ntu_vehicle_brake');
  await page.fill('#start-duration', '600'); // a busy machine must not see it end first
  await page.click('#start-btn');
  await waitFor(page, () => { const p = window.tvsim.livePlots.find((x) => x.id === 'yaw'); return p && p.u && p.u.data[0].length > 50; }, null, 'the yaw plot to draw');
  const live = await checkExport(page, '.plot-box[data-plot="yaw"]', { series: ['yaw rate', 'reference'], labels: ['Yaw rate and its reference', 't (s)', 'deg/s'] });
  if (!/ntu_vehicle_brake.*yaw/.test(live.names[0])) fail(`the live plot is saved as ${live.names[0]}`);
  // Every live plot has the buttons (the "Any channel" plot too).
  const missing = await page.evaluate(() => window.tvsim.livePlots.filter((p) => !p.box.querySelector('.plot-save-png') || !p.box.querySelector('.plot-save-svg')).map((p) => p.id));
  if (missing.length) fail(`live plots without the save buttons: ${missing}`);
  // Compare, with a second run of the same preset: the overlay has a path per run,
  // the difference plot one.
  await page.click('#tab-start');
  await page.click('#start-btn');
  await waitFor(page, () => window.tvsim.sessions.size === 2, null, 'the second session');
  await page.click('#tab-compare');
  await waitFor(page, () => { const p = window.tvsim.cmpDiffPlots[0]; return p && p.u && p.u.data[0].length > 50 && p.u.data[1].some((v) => v !== null); }, null, 'the first difference plot');
  await checkExport(page, '.plot-box[data-plot="cmpd1"]', { series: ['B − A'], labels: ['B − A', 't (s)'] });
  await checkExport(page, '.plot-box[data-plot="cmp1"]', { series: ['A: ', 'B: '], labels: ['A and B'] });
  // Batch: the KPI over the swept parameter (one point per run) and its buttons.
  await page.click('#tab-start');
  await useBuilder(page, { 'b-vehicle': 'toyota_new_ev', 'b-mech': 'ntu', 'b-man': 'step_steer', 'b-amp': 1.7, 'b-tstart': 0.5, 'b-speed': 60, 'b-tvd': 10, 'b-mu': 1, 'b-name': 'export_sweep' });
  await page.click('#tab-batch');
  await page.selectOption('#batch-base', 'builder');
  await page.fill('#batch-duration', '1');
  await page.fill('#p1-path', '/road/mu');
  await page.fill('#p1-values', '0.5, 0.8, 1.0');
  await page.fill('#p2-path', '');
  await page.fill('#p2-values', '');
  await page.click('#batch-submit');
  await waitFor(page, () => document.getElementById('batch-state').dataset.state === 'done' && document.querySelector('#kpi-plot').dataset.points === '3', null, 'the sweep and its KPI plot');
  const kpi = await page.$eval('#kpi-select', (s) => s.value);
  await checkExport(page, '#kpi-plot', { series: [], points: [3], labels: [kpi, '/road/mu'] });
  await page.close();
});

async function startPreset(page) {
  await page.click('#tab-start');
  await page.selectOption('#bundled-select', 'ntu_vehicle_brake');
  await page.fill('#start-duration', '600'); // a busy machine must not see it end first
  await page.click('#start-btn');
  await waitFor(page, () => window.tvsim.livePlots.length > 5 && window.tvsim.livePlots.every((p) => p.u || p.box.hidden), null, 'the live plots');
}

const liveState = (page) => page.evaluate(() => ({
  order: window.tvsim.livePlots.map((p) => p.id),
  dom: [...document.querySelectorAll('#live-plots > .plot-box')].map((b) => b.dataset.plot),
  hidden: window.tvsim.livePlots.filter((p) => p.box.hidden).map((p) => p.id),
  large: window.tvsim.livePlots.filter((p) => p.box.classList.contains('large')).map((p) => `${p.id}:${p.u && p.u.height}`),
  any: document.getElementById('any-channel').value,
  win: document.getElementById('win-select').value,
  viewWin: window.tvsim.liveView.win,
  tab: window.tvsim.activeTab,
}));

test('the live layout (plots shown, order, size, channel, window) and the tab survive a reload', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.evaluate(() => { for (const k of Object.keys(localStorage)) if (k.startsWith('tvsim.layout.')) localStorage.removeItem(k); });
  await startPreset(page);
  const before = await liveState(page);
  // Hide the split plot, move the yaw-moment plot one place earlier, make the
  // yaw plot large, pick vx for "Any channel", a 30 s window, then the Compare tab.
  await page.click('.plot-box[data-plot="split"] .plot-hide');
  await page.click('.plot-box[data-plot="ymoment"] .plot-move-up');
  await page.click('.plot-box[data-plot="yaw"] .plot-size');
  await page.selectOption('#any-channel', 'vx');
  await page.selectOption('#win-select', '30');
  const set = await liveState(page);
  const i = before.order.indexOf('ymoment');
  const want = before.order.slice();
  [want[i - 1], want[i]] = [want[i], want[i - 1]];
  if (JSON.stringify(set.order) !== JSON.stringify(want) || JSON.stringify(set.dom) !== JSON.stringify(want)) fail(`moving a plot gave ${set.order} (page ${set.dom}), want ${want}`);
  if (JSON.stringify(set.hidden) !== '["split"]' || JSON.stringify(set.large) !== '["yaw:340"]') fail(`hidden ${set.hidden}, large ${set.large}`);
  await page.click('#tab-compare');
  await page.reload();
  await page.waitForSelector('body[data-ready="1"]');
  await waitFor(page, () => document.getElementById('conn-text').textContent === 'connected', null, 'the WebSocket after the reload');
  const tab = await page.evaluate(() => ({ active: window.tvsim.activeTab, sel: document.getElementById('tab-compare').getAttribute('aria-selected'), shown: !document.getElementById('view-compare').hidden }));
  if (tab.active !== 'compare' || tab.sel !== 'true' || !tab.shown) fail(`after the reload the tab is ${JSON.stringify(tab)}`);
  await startPreset(page);
  const after = await liveState(page);
  for (const k of ['order', 'dom', 'hidden', 'large', 'any', 'win']) {
    if (JSON.stringify(after[k]) !== JSON.stringify(set[k])) fail(`after the reload ${k} is ${JSON.stringify(after[k])}, want ${JSON.stringify(set[k])}`);
  }
  if (after.viewWin !== 30) fail(`the plots' window is ${after.viewWin} s after the reload`);
  // The Plots menu shows a hidden plot again (and remembers it).
  await page.click('#plot-menu summary');
  await page.check('#plot-show-split');
  await waitFor(page, () => !document.querySelector('.plot-box[data-plot="split"]').hidden, null, 'the split plot to show again');
  const saved = await page.evaluate(() => JSON.parse(localStorage.getItem('tvsim.layout.live')));
  if (saved.hidden.length) fail(`the layout still hides ${saved.hidden}`);
  // Reset layout: the defaults, and nothing left under tvsim.layout.*.
  await page.click('#layout-reset');
  const reset = await liveState(page);
  if (JSON.stringify(reset.order) !== JSON.stringify(before.order) || reset.large.length || reset.win !== '10') fail(`after Reset layout: ${JSON.stringify(reset)}`);
  const left = await page.evaluate(() => Object.keys(localStorage).filter((k) => k.startsWith('tvsim.layout.')));
  if (left.length) fail(`Reset layout left ${left}`);
  // A fresh visit (not a reload) opens on Start, whatever tab was saved.
  await page.click('#tab-batch');
  await page.goto(base);
  await page.waitForSelector('body[data-ready="1"]');
  if ((await page.evaluate(() => window.tvsim.activeTab)) !== 'start') fail('a fresh visit does not open on Start');
  // A corrupt entry is ignored: the page loads with the defaults, without errors.
  await page.evaluate(() => { localStorage.setItem('tvsim.layout.live', '{"order": 5, "hidden": "yaw", "window": 7'); localStorage.setItem('tvsim.layout.tab', '"nowhere"'); });
  await page.reload();
  await page.waitForSelector('body[data-ready="1"]');
  await waitFor(page, () => document.getElementById('conn-text').textContent === 'connected', null, 'the WebSocket after the second reload');
  await startPreset(page);
  const dflt = await liveState(page);
  if (JSON.stringify(dflt.order) !== JSON.stringify(before.order) || dflt.hidden.length || dflt.win !== '10') fail(`a corrupt layout gave ${JSON.stringify(dflt)}`);
  await page.evaluate(() => { for (const k of Object.keys(localStorage)) if (k.startsWith('tvsim.layout.')) localStorage.removeItem(k); });
  await page.close();
});

runTests(tests, { acceptDownloads: true });
