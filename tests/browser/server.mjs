// The real `tvsim serve` for the browser tests: a free loopback port (--port 0, read
// from the startup line), a private data directory, web/ and scenarios/ from the
// source tree. stopServer() sends SIGTERM and returns the exit code and signal.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';

// setup(dataDir), when given, runs before the server starts (e.g. `tvsim keys add`).
export function startServer(TVSIM, SOURCE, setup) {
  return new Promise((resolve, reject) => {
    const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'tvsim-browser-'));
    if (setup) setup(path.join(tmp, 'data'));
    const proc = spawn(TVSIM, ['serve', '--port', '0', '--host', '127.0.0.1', '--data-dir', path.join(tmp, 'data'),
      '--web-dir', path.join(SOURCE, 'web'), '--scenarios-dir', path.join(SOURCE, 'scenarios')], { stdio: ['ignore', 'pipe', 'pipe'] });
    let out = '', err = '';
    const timer = setTimeout(() => reject(new Error(`the server did not start: ${out} ${err}`)), 20000);
    proc.stdout.on('data', (d) => {
      out += d;
      const m = /dashboard at http:\/\/[^:]+:(\d+)\//.exec(out);
      if (m) { clearTimeout(timer); resolve({ proc, port: Number(m[1]), tmp, stderr: () => err }); }
    });
    proc.stderr.on('data', (d) => { err += d; });
    proc.on('exit', (code) => { clearTimeout(timer); reject(new Error(`the server exited with ${code}: ${err}`)); });
  });
}

export async function stopServer(srv) {
  if (!srv) return;
  srv.proc.removeAllListeners('exit');
  const done = new Promise((r) => srv.proc.on('exit', (code, sig) => r({ code, sig })));
  srv.proc.kill('SIGTERM');
  const t = setTimeout(() => srv.proc.kill('SIGKILL'), 10000);
  const r = await done;
  clearTimeout(t);
  fs.rmSync(srv.tmp, { recursive: true, force: true });
  return r;
}
