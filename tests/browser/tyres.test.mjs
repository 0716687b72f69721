#!/usr/bin/env node
// Browser tests of the dashboard's Tyres and Validation views (web/js/tyres.js,
// web/js/validation.js): playwright-core
// drives Debian's chromium, headless, against the real `tvsim serve`.
//
//   node tyres.test.mjs --tvsim build/server/tvsim --source . --out build/screenshots
//
// - a bundled .tir scenario started from Start: the four plots hold the server's
//   curves (the same numbers as POST /api/v1/tyres/curves), and each wheel's
//   operating point is drawn and moves as the car steers, on the curve of the
//   plotted load nearest its F_z, with F_y of the sign of alpha (vehicle axes);
// - a scenario from the builder (linear tyre) shows that model's curves;
// - a bundled scenario's tyres without a session; a rig's tyres: the server's
//   error, said on the page.
// - Validation: the report generated on the server while a session streams, its
//   summary per section, and the page itself in a sandboxed iframe.
// Screenshots of both views (Tyres with a live session) at 1280 and 1920 px wide.
// Waits are on behaviour with generous bounds, never on time. Prints
// "N passed, M failed" last and exits 1 on any failure.

import path from 'node:path';
import { runTests, openPage, waitFor as waitForBounded, fail, OUT, TIME_SCALE as SCALE } from './lib.mjs';

// Generous bounds (scaled by TVSIM_TEST_TIME_SCALE in lib.mjs): the report and the
// curves take long on a busy machine.
const waitFor = (page, fn, arg, what, timeout = 120000) => waitForBounded(page, fn, arg, what, timeout);

async function startBundled(page, name, duration) {
  await page.check('input[name=source][value=bundled]');
  await page.selectOption('#bundled-select', name);
  if (duration) await page.fill('#start-duration', String(duration));
  await page.click('#start-btn');
  await waitFor(page, () => document.getElementById('tab-live').getAttribute('aria-selected') === 'true', null, 'the Live view');
}

async function showTyres(page) {
  await page.click('#tab-tyres');
  await waitFor(page, () => window.tvsim.tyres.data && document.querySelectorAll('#tyre-plots figure').length === 4, null, 'the four tyre plots');
}

const tests = [];
const test = (name, fn) => tests.push({ name, fn });

test('a bundled .tir scenario: the server\'s curves, and each wheel moving on the curve of its nearest load', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await startBundled(page, 'mf_passenger_step_steer', 600); // long enough to drive it afterwards
  await showTyres(page);
  // The page plots what the endpoint answers for the same request.
  const check = await page.evaluate(async () => {
    const t = window.tvsim.tyres;
    const body = t.body;
    const name = body.preset || (body.scenario && body.scenario.name);
    if (name !== 'mf_passenger_step_steer') return { name };
    const r = await fetch('/api/v1/tyres/curves', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) });
    const want = await r.json();
    const plots = t.plots.map((p) => ({ lon: p.lon, axle: p.axle, data: p.u.data.map((c) => Array.from(c)) }));
    return { want, plots, info: document.getElementById('tyre-info').textContent };
  });
  if (!check.want) fail(`the page asked for the tyres of ${check.name}`);
  if (!/Front: MF 6\.1 from \.tir/.test(check.info) || !/Rear: MF 6\.1/.test(check.info)) fail(`tyre info: ${check.info}`);
  if (check.plots.length !== 4) fail(`${check.plots.length} plots`);
  for (const p of check.plots) {
    const ax = check.want.axles[p.axle];
    const fam = p.lon ? ax.longitudinal : ax.lateral;
    if (p.data.length !== 1 + fam.length || fam.length !== 3) fail(`plot ${p.axle}/${p.lon}: ${p.data.length - 1} curves`);
    const x = p.lon ? check.want.kappa : check.want.alpha.map((v) => v * 180 / Math.PI);
    if (x.some((v, i) => Math.abs(v - p.data[0][i]) > 1e-9)) fail('the plotted slips differ from the server\'s');
    fam.forEach((c, i) => {
      const y = p.lon ? c.fx : c.fy;
      if (y.some((v, j) => v !== p.data[i + 1][j])) fail(`curve ${i} of plot ${p.axle}/${p.lon} differs from the server's`);
    });
  }
  // Vehicle axes: positive alpha, positive F_y on the plotted lateral curves.
  const lat = check.want.axles[0].lateral[1];
  const iPos = check.want.alpha.findIndex((v) => v > 0.05);
  if (!(lat.fy[iPos] > 0)) fail(`F_y at alpha ${check.want.alpha[iPos]} is ${lat.fy[iPos]}, want > 0 (vehicle axes)`);
  // Every plot draws its axle's two wheels.
  await waitFor(page, () => [...document.querySelectorAll('#tyre-plots figure')].every((f) => f.dataset.dots === '2'), null, 'two operating points on every plot');
  // The step steer: the wheels' slip angles grow, F_y has alpha's sign, and the
  // table names the plotted load nearest each wheel's F_z.
  await waitFor(page, () => { const p = window.tvsim.tyres.points; return p.fl && Math.abs(p.fl.alpha) > 0.005 && Math.abs(p.rr.alpha) > 0.003; }, null, 'the wheels\' slip angles to grow in the step steer');
  const pts = await page.evaluate(() => ({ points: window.tvsim.tyres.points, fz: window.tvsim.tyres.data.axles.map((a) => a.fz) }));
  for (const [w, axle] of [['fl', 0], ['fr', 0], ['rl', 1], ['rr', 1]]) {
    const p = pts.points[w];
    if (Math.sign(p.fy) !== Math.sign(p.alpha)) fail(`${w}: F_y ${p.fy} against alpha ${p.alpha}: not the vehicle-axis sign`);
    const best = pts.fz[axle].reduce((b, f) => (Math.abs(f - p.fz) < Math.abs(b - p.fz) ? f : b));
    if (p.curveFz !== best) fail(`${w}: F_z ${p.fz} drawn on the ${p.curveFz} N curve, nearest is ${best}`);
  }
  const rows = await page.$$eval('#tyre-points tbody tr', (r) => r.map((x) => [x.dataset.wheel, ...[...x.cells].map((c) => c.textContent)]));
  if (rows.length !== 4 || rows.some((r) => r[2] === '–')) fail(`the operating-point table: ${JSON.stringify(rows)}`);
  // Steering the other way from Drive moves every dot to the other side.
  if (!(pts.points.fl.alpha > 0)) fail(`the left step gives alpha_fl ${pts.points.fl.alpha}`);
  await page.click('#tab-live');
  await page.$eval('#in-steer', (r) => { r.value = '-2'; r.dispatchEvent(new Event('input')); });
  await showTyres(page);
  await waitFor(page, () => { const p = window.tvsim.tyres.points; return p.fl.alpha < -0.005 && p.fl.fy < 0 && p.rr.alpha < -0.003 && p.rr.fy < 0; }, null, 'the operating points to move to negative slip angles and forces');
  for (const w of [1280, 1920]) {
    await page.setViewportSize({ width: w, height: 1000 });
    await waitFor(page, () => [...document.querySelectorAll('#tyre-plots figure')].every((f) => f.dataset.dots === '2'), null, 'the dots after the resize');
    // The plots relayout after a resize (later on a busy machine): wait for it to settle.
    await page.waitForFunction(() => document.documentElement.scrollWidth <= document.documentElement.clientWidth, null, { timeout: 30000, polling: 200 }).catch(() => {});
    const sw = await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth);
    if (sw > 0) fail(`horizontal scrolling at ${w} px: ${sw} px`);
    await page.screenshot({ path: path.join(OUT, `tyres-${w}.png`), fullPage: true });
  }
  await page.setViewportSize({ width: 1600, height: 1000 });
  await page.close();
});

test('a builder scenario with the linear tyre shows that model', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.check('input[name=source][value=builder]');
  await page.selectOption('#b-vehicle', 'toyota_new_ev');
  await page.selectOption('#b-tire', 'linear');
  await page.fill('#b-duration', '60');
  await page.click('#start-btn');
  await waitFor(page, () => document.getElementById('tab-live').getAttribute('aria-selected') === 'true', null, 'the Live view');
  await showTyres(page);
  const d = await page.evaluate(() => window.tvsim.tyres.data.axles.map((a) => ({ model: a.model, lat: a.lateral[1], alpha: window.tvsim.tyres.data.alpha })));
  for (const a of d) {
    if (a.model !== 'linear') fail(`model ${a.model}, want linear`);
    // Linear: F_y proportional to tan(alpha) at every point.
    const k = a.lat.fy[a.lat.fy.length - 1] / Math.tan(a.alpha[a.alpha.length - 1]);
    if (a.lat.fy.some((v, i) => Math.abs(v - k * Math.tan(a.alpha[i])) > 1e-6 * Math.abs(k))) fail('the linear tyre\'s curve is not linear in tan(alpha)');
  }
  await waitFor(page, () => [...document.querySelectorAll('#tyre-plots figure')].every((f) => f.dataset.dots === '2'), null, 'the builder session\'s operating points');
  await page.close();
});

test('a bundled scenario\'s tyres without a session; a rig has none, and the page says so', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.click('#tab-tyres');
  await waitFor(page, () => /No session in focus/.test(document.getElementById('tyre-status').textContent), null, 'the no-session note');
  await page.selectOption('#tyre-source', 'mf_ev_steady_circle');
  await waitFor(page, () => /MF 6\.2 from \.tir/.test(document.getElementById('tyre-info').textContent), null, 'the EV tyre (MF 6.2)');
  const dots = await page.$$eval('#tyre-plots figure', (f) => f.map((x) => x.dataset.dots));
  if (dots.length !== 4 || dots.some((x) => x !== '0')) fail(`operating points without a session: ${dots}`);
  // Narrower sweeps: the request follows the range lists.
  await page.selectOption('#tyre-kappa-range', '0.1');
  await waitFor(page, () => Math.abs(window.tvsim.tyres.data.kappa[0] + 0.1) < 1e-9, null, 'the kappa sweep of +-0.1');
  await page.selectOption('#tyre-source', 'chen_ntu_tb0');
  await waitFor(page, () => /rig scenario has no tyres/.test(document.getElementById('tyre-status').textContent), null, 'the rig\'s error');
  if ((await page.$$('#tyre-plots figure')).length !== 0) fail('plots for a rig');
  await page.close();
});

test('the Validation tab generates the report on the server while a session streams, then shows it sandboxed', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await startBundled(page, 'toyota_step_steer', 600);
  await page.click('#tab-validation');
  await waitFor(page, () => window.tvsim.validation.status && window.tvsim.validation.status.state === 'idle', null, 'the report\'s status (idle)');
  await page.click('#val-generate');
  await waitFor(page, () => window.tvsim.validation.status.state !== 'idle', null, 'the generation to start');
  // While the server generates it, the live session keeps streaming.
  const s0 = await page.evaluate(() => ({ state: window.tvsim.validation.status.state, n: window.tvsim.focus.store.total }));
  if (s0.state === 'running') {
    if (!(await page.isVisible('#val-progress'))) fail('no progress bar while the report runs');
    await waitFor(page, (n) => window.tvsim.focus.store.total > n + 20, s0.n, 'the session to stream while the report is generated');
  }
  await waitFor(page, () => ['done', 'failed'].includes(window.tvsim.validation.status.state), null, 'the report to finish', 900000);
  const st = await page.evaluate(() => window.tvsim.validation.status);
  if (st.state !== 'done') fail(`the report: ${JSON.stringify(st)}`);
  const sum = await page.textContent('#val-summary');
  const total = st.figures_pass + st.figures_fail;
  if (!sum.includes(`${st.figures_pass} of ${total} figures`) || !sum.startsWith(st.pass ? '✓ PASS' : '✗ FAIL')) fail(`summary "${sum}" against ${JSON.stringify(st)}`);
  const items = await page.$$eval('#val-cases li', (l) => l.map((x) => [x.dataset.case, x.className]));
  if (items.length !== st.cases.length || items.length < 5) fail(`sections listed: ${JSON.stringify(items)}`);
  items.forEach(([id, cls], i) => { if (id !== st.cases[i].id || cls !== (st.cases[i].pass ? 'pass' : 'fail')) fail(`section ${i}: ${id} ${cls}`); });
  const fr = await page.$eval('#val-frame', (f) => ({ src: f.getAttribute('src'), sandbox: f.getAttribute('sandbox'), hidden: f.hidden }));
  if (fr.src !== '/api/v1/report/index.html' || fr.sandbox !== '' || fr.hidden) fail(`the iframe: ${JSON.stringify(fr)}`);
  // The iframe navigates after its src is set (later on a busy machine): the
  // frame locator waits for the report's page to load in it.
  const summary = page.frameLocator('#val-frame').locator('#summary');
  await summary.waitFor({ timeout: 60000 * SCALE }).catch(() => fail('no frame with the report\'s #summary'));
  const inner = await summary.textContent();
  if (inner !== `${st.figures_pass} of ${total} figures pass`) fail(`the page's own summary "${inner}"`);
  for (const w of [1280, 1920]) {
    await page.setViewportSize({ width: w, height: 1000 });
    // The plots relayout after a resize (later on a busy machine): wait for it to settle.
    await page.waitForFunction(() => document.documentElement.scrollWidth <= document.documentElement.clientWidth, null, { timeout: 30000, polling: 200 }).catch(() => {});
    const sw = await page.evaluate(() => document.documentElement.scrollWidth - document.documentElement.clientWidth);
    if (sw > 0) fail(`horizontal scrolling at ${w} px: ${sw} px`);
    await page.screenshot({ path: path.join(OUT, `validation-${w}.png`) });
  }
  await page.setViewportSize({ width: 1600, height: 1000 });
  await page.close();
});

runTests(tests);
