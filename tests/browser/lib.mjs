// Shared by the chromium browser tests: arguments, waits for behaviour with generous
// bounds, opening the page with its console watched (a console error fails the
// test it came in), and a runner that starts the real server and chromium and
// prints "N passed, M failed" last.
//
//   runTests(tests, { viewport, acceptDownloads })   // tests: [{name, fn({ctx, base, OUT})}]

import { chromium } from 'playwright-core';
import { startServer, stopServer } from './server.mjs';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

export const args = Object.fromEntries(process.argv.slice(2).reduce((acc, a, i, all) => {
  if (a.startsWith('--')) acc.push([a.slice(2), all[i + 1] && !all[i + 1].startsWith('--') ? all[i + 1] : '1']);
  return acc;
}, []));
export const TVSIM = args.tvsim;
export const SOURCE = path.resolve(args.source || '.');
export const OUT = path.resolve(args.out || 'screenshots');
const CHROMIUM = process.env.TVSIM_CHROMIUM || '/usr/bin/chromium';
const ONLY = args.only ? new RegExp(args.only) : null;
// Bounds on waits scale with the machine's load, as the server tests' harness does.
export const TIME_SCALE = Number(process.env.TVSIM_TEST_TIME_SCALE) > 0 ? Number(process.env.TVSIM_TEST_TIME_SCALE) : 1;

export function fail(msg) { throw new Error(msg); }

export async function waitFor(page, fn, arg, what, timeout = 90000) { // generous bound: the machine may be busy
  try {
    return await page.waitForFunction(fn, arg, { timeout: timeout * TIME_SCALE, polling: 100 });
  } catch (e) {
    const detail = await page.evaluate(() => (window.tvsim && window.tvsim.consoleErrors || []).join('; ')).catch(() => '');
    fail(`timed out waiting for ${what}${detail ? ` (page errors: ${detail})` : ''}`);
  }
}

export const consoleProblems = [];

export async function openPage(ctx, base, { beforeLoad } = {}) {
  const page = await ctx.newPage();
  if (beforeLoad) await beforeLoad(page);
  page.on('console', (m) => {
    if (m.type() !== 'error') return;
    const url = (m.location() && m.location().url) || '';
    // Chromium logs every 4xx answer as "Failed to load resource"; a validation
    // answer of the API is the API working as documented.
    if (/Failed to load resource: the server responded with a status of 4\d\d/.test(m.text()) &&
        /\/api\/v1\/(scenarios(\/|$)|batches$|validate$|runs$|tyres\/curves$)/.test(url)) return;
    consoleProblems.push(`${m.text()} ${url}`);
  });
  page.on('pageerror', (e) => consoleProblems.push(`page error: ${e.message}`));
  await page.goto(base);
  await page.waitForSelector('body[data-ready="1"]', { timeout: 15000 * TIME_SCALE });
  await waitFor(page, () => document.getElementById('conn-text').textContent === 'connected', null, 'the WebSocket to connect');
  return page;
}

export async function useBuilder(page, fields) {
  await page.check('input[name=source][value=builder]');
  for (const [id, v] of Object.entries(fields)) {
    const tag = await page.$eval(`#${id}`, (e) => e.tagName);
    if (tag === 'SELECT') await page.selectOption(`#${id}`, v);
    else await page.fill(`#${id}`, String(v));
  }
}

export async function runTests(tests, { viewport = { width: 1600, height: 1000 }, acceptDownloads = false } = {}) {
  let passed = 0, failed = 0;
  const missing = [];
  if (!TVSIM || !fs.existsSync(TVSIM)) missing.push(`the tvsim binary (--tvsim ${TVSIM})`);
  if (!fs.existsSync(path.join(SOURCE, 'web/node_modules/uplot/dist/uPlot.iife.min.js'))) missing.push(`uPlot: run "npm ci" in ${path.join(SOURCE, 'web')}`);
  if (!fs.existsSync(CHROMIUM)) missing.push(`chromium at ${CHROMIUM}: apt-get install chromium`);
  if (missing.length) {
    console.log(`cannot run the browser tests; missing: ${missing.join('; ')}`);
    console.log('0 passed, 1 failed');
    process.exit(1);
  }
  fs.mkdirSync(OUT, { recursive: true });
  const srv = await startServer(TVSIM, SOURCE);
  const base = `http://127.0.0.1:${srv.port}/`;
  const udd = fs.mkdtempSync(path.join(os.tmpdir(), 'tvsim-chromium-'));
  const ctx = await chromium.launchPersistentContext(udd, {
    executablePath: CHROMIUM,
    headless: true,
    viewport,
    acceptDownloads,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  for (const p of ctx.pages()) await p.close().catch(() => {});
  try {
    for (const [i, t] of tests.entries()) {
      if (ONLY && !ONLY.test(t.name)) continue;
      const t0 = Date.now();
      const before = consoleProblems.length;
      try {
        await t.fn({ ctx, base, OUT });
        if (consoleProblems.length > before) fail(`console errors: ${consoleProblems.slice(before).join(' | ')}`);
        passed++;
        console.log(`ok - ${t.name} (${((Date.now() - t0) / 1000).toFixed(1)} s)`);
      } catch (e) {
        failed++;
        console.log(`not ok - ${t.name}: ${e.message}`);
        for (const p of ctx.pages()) {
          await p.screenshot({ path: path.join(OUT, `failure-${path.basename(process.argv[1], '.mjs')}-${i}.png`) }).catch(() => {});
          await p.close().catch(() => {});
        }
      }
    }
  } finally {
    await ctx.close().catch(() => {});
    fs.rmSync(udd, { recursive: true, force: true });
    const r = await stopServer(srv);
    if (r && r.code !== 0) { failed++; console.log(`not ok - the server exits cleanly: code ${r.code} signal ${r.sig}\n${srv.stderr()}`); }
  }
  console.log(`screenshots in ${OUT}`);
  console.log(`${passed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
}
