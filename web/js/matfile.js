// A MAT-file (level 5, uncompressed) from the page's samples: one column vector
// of doubles per channel, `units` (a struct of unit strings) and `scenario`
// (JSON text) — the layout `tvsim run --format mat` writes (docs/outputs.md).
// Written from the MAT-File Format document (MathWorks): 128-byte header, then
// tagged data elements padded to 8 bytes. Pure, no DOM.

const miINT8 = 1, miUINT16 = 4, miINT32 = 5, miUINT32 = 6, miDOUBLE = 9, miMATRIX = 14;
const mxSTRUCT = 2, mxCHAR = 4, mxDOUBLE = 6;

// A valid MATLAB name: letters, digits, '_', starting with a letter, <= 63.
export function matName(s) {
  let n = String(s).replace(/^\/+/, '').replace(/[^A-Za-z0-9_]/g, '_');
  if (!/^[A-Za-z]/.test(n)) n = 'x' + n;
  return n.slice(0, 63);
}

export function uniqueNames(names, reserved = []) {
  const taken = new Set(reserved), out = [];
  for (const raw of names) {
    const base = matName(raw);
    let n = base;
    for (let k = 2; taken.has(n); k++) n = base.slice(0, 63 - String(k).length - 1) + '_' + k;
    taken.add(n);
    out.push(n);
  }
  return out;
}

function element(type, bytes) {
  const pad = (8 - (bytes.length % 8)) % 8;
  const out = new Uint8Array(8 + bytes.length + pad);
  const dv = new DataView(out.buffer);
  dv.setUint32(0, type, true);
  dv.setUint32(4, bytes.length, true);
  out.set(bytes, 8);
  return out;
}

function concat(parts) {
  const out = new Uint8Array(parts.reduce((n, p) => n + p.length, 0));
  let o = 0;
  for (const p of parts) { out.set(p, o); o += p.length; }
  return out;
}

function u32(values) {
  const b = new Uint8Array(values.length * 4), dv = new DataView(b.buffer);
  values.forEach((v, i) => dv.setUint32(i * 4, v, true));
  return b;
}

function i32(values) {
  const b = new Uint8Array(values.length * 4), dv = new DataView(b.buffer);
  values.forEach((v, i) => dv.setInt32(i * 4, v, true));
  return b;
}

function ascii(s) {
  return Uint8Array.from(s, (c) => c.charCodeAt(0) & 0x7f);
}

function matrix(cls, dims, name, body) {
  return element(miMATRIX, concat([
    element(miUINT32, u32([cls, 0])), element(miINT32, i32(dims)), element(miINT8, ascii(name)), ...body]));
}

function doubles(name, values) {
  const b = new Uint8Array(values.length * 8), dv = new DataView(b.buffer);
  for (let i = 0; i < values.length; i++) dv.setFloat64(i * 8, values[i] ?? NaN, true);
  return matrix(mxDOUBLE, [values.length, values.length ? 1 : 0], name, [element(miDOUBLE, b)]);
}

function chars(name, text) {
  const b = new Uint8Array(text.length * 2), dv = new DataView(b.buffer); // UTF-16 code units
  for (let i = 0; i < text.length; i++) dv.setUint16(i * 2, text.charCodeAt(i), true);
  return matrix(mxCHAR, [1, text.length], name, [element(miUINT16, b)]);
}

function struct(name, fields) { // fields: [[name, element without name]...], 1x1
  const len = 64;
  const names = new Uint8Array(fields.length * len);
  fields.forEach(([f], i) => names.set(ascii(f).slice(0, len - 1), i * len));
  return matrix(mxSTRUCT, [1, 1], name, [
    element(miINT32, i32([len])), element(miINT8, names), ...fields.map(([, v]) => v)]);
}

// columns: {name: Float64Array | number[]} in channel order; units: {name: unit}.
export function matFile(columns, units, scenarioText, note = 'TVSim dashboard') {
  const header = new Uint8Array(128).fill(0x20);
  header.set(ascii(`MATLAB 5.0 MAT-file, written by ${note}`.slice(0, 116)));
  header.fill(0, 116, 124);
  const hv = new DataView(header.buffer);
  hv.setUint16(124, 0x0100, true);
  header[126] = 'I'.charCodeAt(0);
  header[127] = 'M'.charCodeAt(0);
  const chans = Object.keys(columns);
  const names = uniqueNames(chans, ['units', 'scenario']);
  const parts = [header];
  chans.forEach((c, i) => parts.push(doubles(names[i], Array.from(columns[c]))));
  parts.push(struct('units', chans.map((c, i) => [names[i], chars('', units[c] || '')])));
  parts.push(chars('scenario', scenarioText || ''));
  return concat(parts);
}
