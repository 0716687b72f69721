#!/usr/bin/env node
// The dashboard in Firefox: a smoke test over WebDriver BiDi, which Firefox speaks
// natively (playwright-core drives only its own patched Firefox builds, and none can
// be downloaded here). Debian's firefox-esr, headless, against the real server.
//
//   node --experimental-websocket firefox.test.mjs --tvsim build/server/tvsim --source . --out DIR
//
// Without firefox-esr (TVSIM_FIREFOX overrides the path) it reports a skip and exits
// 77, which ctest shows as "Skipped". Prints "N passed, M failed" last.

import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { startServer, stopServer } from './server.mjs';

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
const FIREFOX = process.env.TVSIM_FIREFOX || '/usr/bin/firefox-esr';
const SOURCE = path.resolve(args.source || '.');
const OUT = path.resolve(args.out || 'screenshots');

if (!fs.existsSync(FIREFOX)) {
  console.log(`skip - no Firefox at ${FIREFOX} (apt-get install firefox-esr)`);
  console.log('0 passed, 0 failed, 1 skipped');
  process.exit(77);
}
if (typeof WebSocket === 'undefined') {
  console.log('not ok - this node has no WebSocket client (run with --experimental-websocket, node >= 20.10)');
  console.log('0 passed, 1 failed');
  process.exit(1);
}

class Bidi {
  constructor(url) {
    this.ws = new WebSocket(url);
    this.id = 0;
    this.pending = new Map();
    this.logs = [];
    this.ws.onmessage = (e) => {
      const m = JSON.parse(e.data);
      if (m.id && this.pending.has(m.id)) {
        const p = this.pending.get(m.id);
        this.pending.delete(m.id);
        if (m.type === 'error') p.reject(new Error(`${m.error}: ${m.message}`)); else p.resolve(m.result);
      } else if (m.method === 'log.entryAdded') {
        this.logs.push(m.params);
      }
    };
  }
  opened() { return new Promise((r, j) => { this.ws.onopen = r; this.ws.onerror = j; }); }
  send(method, params = {}) {
    const id = ++this.id;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject });
      this.ws.send(JSON.stringify({ id, method, params }));
    });
  }
}

function launchFirefox(profile) {
  return new Promise((resolve, reject) => {
    const proc = spawn(FIREFOX, ['--headless', '--no-remote', '--remote-debugging-port', '0', '--profile', profile],
      { stdio: ['ignore', 'pipe', 'pipe'] });
    let text = '';
    const timer = setTimeout(() => reject(new Error(`Firefox did not start: ${text.slice(-500)}`)), 30000);
    const on = (d) => {
      text += d;
      const m = /WebDriver BiDi listening on (ws:\/\/\S+)/.exec(text);
      if (m) { clearTimeout(timer); resolve({ proc, url: m[1] }); }
    };
    proc.stdout.on('data', on);
    proc.stderr.on('data', on);
    proc.on('exit', (code) => { clearTimeout(timer); reject(new Error(`Firefox exited with ${code}: ${text.slice(-500)}`)); });
  });
}

let passed = 0, failed = 0;
async function check(name, fn) {
  try { await fn(); passed++; console.log(`ok - ${name}`); } catch (e) { failed++; console.log(`not ok - ${name}: ${e.message}`); }
}

async function main() {
  fs.mkdirSync(OUT, { recursive: true });
  const srv = await startServer(args.tvsim, SOURCE);
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'tvsim-firefox-'));
  let ff = null;
  try {
    ff = await launchFirefox(profile);
    const b = new Bidi(`${ff.url}/session`);
    await b.opened();
    await b.send('session.new', { capabilities: {} });
    await b.send('session.subscribe', { events: ['log.entryAdded'] });
    const context = (await b.send('browsingContext.getTree')).contexts[0].context;
    await b.send('browsingContext.setViewport', { context, viewport: { width: 1600, height: 1000 } });
    const ev = async (expr) => {
      const r = await b.send('script.evaluate', { expression: expr, target: { context }, awaitPromise: true });
      if (r.type === 'exception') throw new Error(r.exceptionDetails.text);
      return r.result.value;
    };
    // Waits for a page condition (behaviour, not time); the deadline only stops a hang.
    const until = async (expr, what) => {
      const deadline = Date.now() + 90000; // generous: the machine may be busy (a wait on an event, not a sleep)
      while (!(await ev(`!!(${expr})`))) {
        if (Date.now() > deadline) throw new Error(`timed out waiting for ${what}`);
        await new Promise((r) => setTimeout(r, 100));
      }
    };
    const errors = () => b.logs.filter((l) => l.level === 'error' && !/\/api\/v1\/scenarios/.test(`${l.text} ${(l.stackTrace && JSON.stringify(l.stackTrace)) || ''}`)).map((l) => l.text);

    await check('the page loads in Firefox, and a preset streams into the plots', async () => {
      await b.send('browsingContext.navigate', { context, url: `http://127.0.0.1:${srv.port}/`, wait: 'complete' });
      await until('document.body.dataset.ready === "1" && document.getElementById("conn-text").textContent === "connected"', 'the page and its WebSocket');
      // 600 s instead of the preset's 8: on a busy machine the run must not end
      // before the steering check below.
      await ev('document.getElementById("start-duration").value = "600"');
      await ev('document.getElementById("start-btn").click()');
      await until('window.tvsim.focus && window.tvsim.livePlots.length > 5', 'the live plots');
      await until('Number(document.querySelector(\'.plot-box[data-plot="yaw"]\').dataset.points) > 0', 'data');
      const n = await ev('Number(document.querySelector(\'.plot-box[data-plot="yaw"]\').dataset.points)');
      await until(`Number(document.querySelector('.plot-box[data-plot="yaw"]').dataset.points) > ${n} && window.tvsim.livePlots[0].u.data[0].length > 0`, 'the point count to grow');
    });
    await check('in Firefox, steering flips the yaw rate and the TVD switch reaches the server', async () => {
      await ev('(() => { const r = document.getElementById("in-steer"); r.value = "-2"; r.dispatchEvent(new Event("input")); })()');
      await until('Number(document.querySelector("#ro-yaw_rate").dataset.value) < -0.5', 'a negative yaw rate');
      await ev('document.getElementById("tvd-toggle").click()');
      await until('[...document.querySelectorAll("#event-log li[data-kind=input] .text")].some((t) => /^tv_brake = /.test(t.textContent))', "the server's tv_brake input event");
      const shot = await b.send('browsingContext.captureScreenshot', { context });
      fs.writeFileSync(path.join(OUT, 'firefox-live.png'), Buffer.from(shot.data, 'base64'));
    });
    await check('no console errors in Firefox', async () => {
      const e = [...errors(), ...(await ev('JSON.stringify(window.tvsim.consoleErrors)').then(JSON.parse))];
      if (e.length) throw new Error(e.join(' | '));
    });
    await b.send('session.end').catch(() => {});
  } catch (e) {
    failed++;
    console.log(`not ok - the Firefox run: ${e.message}`);
  } finally {
    if (ff) {
      ff.proc.removeAllListeners('exit');
      const gone = new Promise((r) => ff.proc.on('exit', r));
      ff.proc.kill('SIGTERM');
      const t = setTimeout(() => ff.proc.kill('SIGKILL'), 10000);
      await gone;
      clearTimeout(t);
    }
    fs.rmSync(profile, { recursive: true, force: true });
    await stopServer(srv);
  }
  console.log(`${passed} passed, ${failed} failed`);
  process.exit(failed ? 1 : 0);
}

main().catch((e) => { console.log(`not ok - ${e.stack || e}`); console.log(`${passed} passed, ${failed + 1} failed`); process.exit(1); });
