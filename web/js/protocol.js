// The WebSocket client of protocol tvsim.v1 (docs/protocol.md): requests carry an
// id and resolve on the reply with the same id (an "error" with that id rejects);
// frames, events and unsolicited "closed" messages go to listeners. On a dropped
// connection it reconnects with backoff and re-attaches the sessions it owned
// (with their control tokens), so a server restart or a network blip does not
// lose the user's work while the server still keeps the session (its grace period).

export const PROTOCOL = 'tvsim.v1';

// A binary frame (docs/protocol.md, frame_binary: subscribe "encoding" f32 or f64)
// as the JSON frame's object; null when the header is not one. Little-endian.
export function decodeFrame(buf) {
  if (buf.byteLength < 59) return null;
  const v = new DataView(buf);
  const magic = String.fromCharCode(v.getUint8(0), v.getUint8(1), v.getUint8(2), v.getUint8(3));
  const size = v.getUint8(5), head = v.getUint16(6, true);
  const n = v.getUint32(52, true), m = v.getUint16(56, true), idLen = v.getUint8(58);
  if (magic !== 'TVSF' || v.getUint8(4) !== 1 || (size !== 4 && size !== 8) ||
      59 + idLen > head || buf.byteLength < head + n * m * size) return null;
  const session = String.fromCharCode(...new Uint8Array(buf, 59, idLen));
  const samples = new Array(n);
  for (let i = 0, at = head; i < n; i++) {
    const row = new Array(m);
    for (let j = 0; j < m; j++, at += size) row[j] = size === 8 ? v.getFloat64(at, true) : v.getFloat32(at, true);
    samples[i] = row;
  }
  return {
    type: 'frame', session, seq: Number(v.getBigUint64(8, true)), k0: Number(v.getBigInt64(16, true)),
    dt: v.getFloat64(24, true), dropped: Number(v.getBigUint64(40, true)), epoch: v.getUint32(48, true),
    samples, encoding: size === 8 ? 'f64' : 'f32',
  };
}

export class ProtocolError extends Error {
  constructor(msg) {
    super(msg.message || msg.code || 'error');
    this.code = msg.code;
    this.path = msg.path || '';
    this.msg = msg;
  }
}

export class Connection {
  constructor(url) {
    this.url = url;
    this.nextId = 1;
    this.pending = new Map();
    this.listeners = new Map();
    this.ws = null;
    this.open = false;
    this.backoff = 500;
    this.owned = new Map(); // session id -> {token, subscribe}
    this.queue = [];
    this.binaryFrames = 0; // frames that came as binary messages
  }

  on(type, fn) {
    if (!this.listeners.has(type)) this.listeners.set(type, []);
    this.listeners.get(type).push(fn);
  }

  emit(type, msg) {
    for (const fn of this.listeners.get(type) || []) {
      try { fn(msg); } catch (e) { console.error(e); }
    }
  }

  connect() {
    const ws = new WebSocket(this.url, PROTOCOL);
    ws.binaryType = 'arraybuffer';
    this.ws = ws;
    ws.onopen = () => {
      this.open = true;
      this.backoff = 500;
      this.emit('open');
      for (const m of this.queue.splice(0)) ws.send(m);
      this.reattach();
    };
    ws.onmessage = (e) => this.receive(e.data);
    ws.onclose = (e) => {
      const wasOpen = this.open;
      this.open = false;
      this.ws = null;
      for (const [, p] of this.pending) p.reject(new ProtocolError({ code: 'disconnected', message: 'the connection closed' }));
      this.pending.clear();
      this.emit('down', { code: e.code, reason: e.reason, wasOpen });
      setTimeout(() => this.connect(), this.backoff);
      this.backoff = Math.min(this.backoff * 2, 8000);
    };
  }

  async reattach() {
    for (const [session, info] of this.owned) {
      try {
        await this.request({ type: 'attach', session, token: info.token });
        if (info.subscribe) await this.request({ type: 'subscribe', session, ...info.subscribe });
        this.emit('reattached', { session });
      } catch (e) {
        this.owned.delete(session);
        this.emit('lost', { session, error: e });
      }
    }
  }

  receive(text) {
    if (text instanceof ArrayBuffer) {
      const frame = decodeFrame(text);
      if (frame) { this.binaryFrames++; this.emit('frame', frame); }
      return;
    }
    let msg;
    try { msg = JSON.parse(text); } catch { return; }
    if (msg.type === 'frame') { this.emit('frame', msg); return; }
    if (msg.id !== undefined && this.pending.has(msg.id)) {
      const p = this.pending.get(msg.id);
      // A create with a nested subscribe answers "created" then "subscribed" (same id).
      if (msg.type === 'error') { this.pending.delete(msg.id); p.reject(new ProtocolError(msg)); return; }
      if (!p.wait || p.wait === msg.type) { this.pending.delete(msg.id); p.resolve(msg); }
      else p.early.push(msg);
      if (msg.type !== 'closed' && msg.type !== 'error') this.emit(msg.type, msg);
      if (msg.type === 'closed') this.emit('closed', msg);
      return;
    }
    this.emit(msg.type, msg);
  }

  send(msg) {
    const text = JSON.stringify(msg);
    if (this.open) this.ws.send(text);
    else this.queue.push(text);
  }

  // Sends msg with a fresh id; resolves with the reply (of type `wait` if given).
  request(msg, wait) {
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject, wait, early: [] });
      this.send({ ...msg, id });
    });
  }
}
