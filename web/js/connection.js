// The WebSocket connection (tvsim.v1, js/protocol.js) and what its messages do
// to the page: frames into the sessions' stores, events and closings into the log.

import { $ } from './dom.js';
import { Connection } from './protocol.js';
import { authKey, askKey, forgetKey } from './auth.js';

// deps: log(session, event), checkSaturation(session), renderBar().
export function initConnection(app, deps) {
  const { log } = deps;
  const proto = location.protocol === 'https:' ? 'wss:' : 'ws:';
  const conn = new Connection(`${proto}//${location.host}/ws`);
  app.conn = conn;
  // Access control: the key goes first on every (re)connect (docs/protocol.md, hello);
  // a refused one is asked for again, and the reconnect then sends it.
  let sentKey = '';
  conn.on('open', () => { sentKey = authKey(); if (sentKey) conn.ws.send(JSON.stringify({ type: 'hello', key: sentKey })); });
  conn.on('error', (m) => {
    if (m.code !== 'unauthorized') return;
    if (sentKey && authKey() === sentKey) forgetKey(); // not a key typed since
    if (!authKey()) askKey(m.message);
  });
  const status = (ok, text) => { $('conn-dot').className = `dot ${ok ? 'ok' : 'bad'}`; $('conn-text').textContent = text; };
  conn.on('open', () => status(true, 'connected'));
  conn.on('down', (e) => status(false, e.wasOpen ? 'disconnected, reconnecting…' : 'cannot connect, retrying…'));
  conn.on('frame', (m) => {
    const s = app.sessions.get(m.session);
    if (!s) return;
    const before = s.epoch;
    s.onFrame(m);
    if (s.epoch !== before) { s.phaseIdx = 0; log(s, { t: 0, kind: 'session', text: `reset (epoch ${s.epoch})`, marker: null }); }
    deps.checkSaturation(s);
    // Manoeuvre phases the page knows (the builder's), logged as they are reached.
    const now = s.now();
    while (s.phaseIdx < s.phases.length && s.phases[s.phaseIdx][0] <= now + 1e-9) {
      const [t, name] = s.phases[s.phaseIdx++];
      log(s, { t, kind: 'phase', text: `${name} (dashboard)` });
    }
  });
  conn.on('event', (m) => {
    const s = app.sessions.get(m.session);
    if (!s) return;
    if (m.kind === 'finished') { s.state = 'finished'; deps.renderBar(); }
    // A server that does not know a core event kind yet sends "other"; the core's
    // saturation and phase events say so in their text.
    let kind = m.kind;
    if (kind === 'other' && /saturat|within (its |the )?limits?/i.test(m.text || '')) kind = 'saturation';
    if (kind === 'other' && /\bphase\b/i.test(m.text || '')) kind = 'phase';
    log(s, { t: m.t, kind, text: m.text, marker: kind === 'input' ? '#9aa5b8' : undefined });
  });
  conn.on('closed', (m) => {
    const s = app.sessions.get(m.session);
    if (!s) return;
    s.closed = true;
    s.state = 'closed';
    log(s, { t: s.now(), kind: m.reason === 'error' ? 'error' : 'session', text: `closed: ${m.message || m.reason}` });
    app.conn.owned.delete(s.id);
    deps.renderBar();
  });
  conn.on('error', (m) => {
    const s = m.session && app.sessions.get(m.session);
    if (s) log(s, { t: s.now(), kind: 'error', text: m.message });
  });
  conn.on('lost', ({ session }) => {
    const s = app.sessions.get(session);
    if (s) { s.closed = true; s.state = 'lost'; log(s, { t: s.now(), kind: 'error', text: 'the server no longer has this session' }); deps.renderBar(); }
  });
  conn.connect();
  return conn;
}
