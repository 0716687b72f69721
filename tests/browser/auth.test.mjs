#!/usr/bin/env node
// The dashboard against a server with an API key (docs/security.md): it asks for the
// key when health says auth is on, keeps it in sessionStorage for the browser
// session, sends it as Bearer on fetch and as hello on the WebSocket, and asks again
// for a wrong one.
//
//   node auth.test.mjs --tvsim build/server/tvsim --source .
//
// Prints "N passed, M failed" last and exits 1 on any failure.

import { chromium } from 'playwright-core';
import { execFileSync } from 'node:child_process';
import path from 'node:path';
import { startServer, stopServer } from './server.mjs';

const args = Object.fromEntries(process.argv.slice(2).reduce((acc, a, i, all) => {
  if (a.startsWith('--')) acc.push([a.slice(2), all[i + 1] && !all[i + 1].startsWith('--') ? all[i + 1] : '1']);
  return acc;
}, []));
const TVSIM = args.tvsim;
const SOURCE = path.resolve(args.source || '.');
const CHROMIUM = process.env.TVSIM_CHROMIUM || '/usr/bin/chromium';
const BOUND = 90000; // generous: the machine may be busy

let passed = 0, failed = 0;
const check = (ok, what) => { if (ok) passed++; else { failed++; console.log(`FAIL: ${what}`); } };

let key = '';
const srv = await startServer(TVSIM, SOURCE, (dataDir) => {
  key = execFileSync(TVSIM, ['keys', 'add', 'ui', '--role', 'runner', '--data-dir', dataDir],
    { encoding: 'utf8', stdio: ['ignore', 'pipe', 'ignore'] }).trim();
});
const browser = await chromium.launch({ executablePath: CHROMIUM, args: ['--no-sandbox'] });
try {
  const base = `http://127.0.0.1:${srv.port}/`;
  const ctx = await browser.newContext();
  const page = await ctx.newPage();
  await page.goto(base);
  // Health says a key is needed: the dialog asks before anything else talks to the API.
  await page.waitForSelector('#auth-dialog', { timeout: BOUND });
  check(await page.isVisible('#auth-key'), 'the key dialog shows');
  await page.fill('#auth-key', key);
  await page.click('#auth-ok');
  await page.waitForSelector('body[data-ready="1"]', { timeout: BOUND });
  await page.waitForFunction(() => document.getElementById('conn-text').textContent === 'connected', null, { timeout: BOUND });
  check(await page.evaluate(() => sessionStorage.getItem('tvsim.key')) === key, 'the key is kept in sessionStorage');
  // The WebSocket said hello with it: a request is answered, the connection stays up.
  const pong = await page.evaluate(() => window.tvsim.conn.request({ type: 'ping' }).then((m) => m.type, (e) => `error ${e.code}`));
  check(pong === 'pong', `the WebSocket is let in after hello: ${pong}`);
  const created = await page.evaluate(() => window.tvsim.conn.request({ type: 'create', preset: 'toyota_new_ev', paused: true })
    .then((m) => m.type, (e) => `error ${e.code}`));
  check(created === 'created', `a runner key creates a session from the page: ${created}`);
  // fetch() carries the key as Bearer.
  const status = await page.evaluate(() => fetch('/api/v1/presets').then((r) => r.status));
  check(status === 200, `fetch sends the key: ${status}`);
  check((await page.evaluate(() => window.tvsim.presets !== null)), 'the catalogue loaded with the key');

  // A reload in the same browser session needs no key again.
  await page.reload();
  await page.waitForSelector('body[data-ready="1"]', { timeout: BOUND });
  check(!(await page.$('#auth-dialog')), 'no dialog after a reload: the key is remembered');

  // A wrong key: the server refuses, the page forgets it and asks again.
  await page.evaluate(() => sessionStorage.setItem('tvsim.key', 'tvsk_wrong'));
  await page.reload();
  await page.waitForSelector('#auth-dialog', { timeout: BOUND });
  check(await page.evaluate(() => sessionStorage.getItem('tvsim.key')) === null, 'a refused key is forgotten');
  await page.fill('#auth-key', key);
  await page.click('#auth-ok');
  // The refused connection reconnects (with backoff) and says hello with the new key.
  let pong2 = '';
  for (const end = Date.now() + BOUND; pong2 !== 'pong' && Date.now() < end;) {
    pong2 = await page.evaluate(() => new Promise((resolve) => {
      const c = window.tvsim.conn;
      if (!c.open) { setTimeout(() => resolve('not open'), 200); return; }
      c.request({ type: 'ping' }).then((m) => resolve(m.type), (e) => resolve(`error ${e.code}`));
    }));
  }
  check(pong2 === 'pong', `connected again with the right key: ${pong2}`);
  await ctx.close();
} catch (e) {
  failed++;
  console.log(`FAIL: ${e.stack || e}`);
} finally {
  await browser.close();
  const r = await stopServer(srv);
  check(r && r.code === 0, `the server exits 0: ${JSON.stringify(r)}`);
}
console.log(`${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
