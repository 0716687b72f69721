// The scenario schema in the page (GET /api/v1/schemas/scenario.json, JSON Schema
// 2020-12): a small validator for the subset the schema uses, and what may go at
// a place in a document (field names and enum values) for the editor's completion.
// Pure functions of (schema, document); no dependencies.
//
// Keywords: type, enum, const, minimum, maximum, exclusiveMinimum,
// exclusiveMaximum, minLength, maxLength, minItems, maxItems, required,
// properties, additionalProperties, items, prefixItems, allOf, anyOf, oneOf, not,
// if/then/else, dependentRequired, $ref within the document, and the boolean
// schemas true/false. Annotations (description, default, x-unit) are read for
// messages and completion. Any other keyword is ignored (valid), as 2020-12 does
// for unknown keywords; the server's validation remains the authority.

const MAX_ERRORS = 50;

function esc(k) { return String(k).replace(/~/g, '~0').replace(/\//g, '~1'); }
export function pointer(segs) { return segs.map((s) => `/${esc(s)}`).join(''); }

function typeOf(v) {
  if (v === null) return 'null';
  if (Array.isArray(v)) return 'array';
  if (typeof v === 'number') return Number.isInteger(v) ? 'integer' : 'number';
  return typeof v; // string, boolean, object
}

function hasType(v, t) {
  const a = typeOf(v);
  return a === t || (t === 'number' && a === 'integer');
}

// '#/$defs/x' within the document.
export function resolveRef(root, ref) {
  if (typeof ref !== 'string' || !ref.startsWith('#')) return true;
  let s = root;
  for (const k of ref.slice(1).split('/').filter(Boolean).map((x) => x.replace(/~1/g, '/').replace(/~0/g, '~'))) {
    if (s === null || typeof s !== 'object' || !(k in s)) return true;
    s = s[k];
  }
  return s;
}

function show(v) {
  const s = JSON.stringify(v);
  return s && s.length > 60 ? `${s.slice(0, 57)}...` : s;
}

// Levenshtein distance, for "did you mean".
function distance(a, b) {
  const d = Array.from({ length: a.length + 1 }, (_, i) => [i]);
  for (let j = 1; j <= b.length; j++) d[0][j] = j;
  for (let i = 1; i <= a.length; i++) {
    for (let j = 1; j <= b.length; j++) d[i][j] = Math.min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] === b[j - 1] ? 0 : 1));
  }
  return d[a.length][b.length];
}

export function closest(word, names) {
  let best = null, bd = Infinity;
  for (const n of names) {
    const dd = distance(word.toLowerCase(), n.toLowerCase());
    if (dd < bd) { bd = dd; best = n; }
  }
  return best !== null && bd <= Math.max(1, Math.floor(word.length / 3)) ? best : null;
}

// "when mode is rig" for an `if` of the form {required: [k], properties: {k: {const: v}}}.
function condition(ifs) {
  if (!ifs || typeof ifs !== 'object' || !ifs.properties) return '';
  const parts = [];
  for (const [k, p] of Object.entries(ifs.properties)) {
    if (p && typeof p === 'object' && 'const' in p) parts.push(`${k} is ${show(p.const)}`);
    else if (p && typeof p === 'object' && Array.isArray(p.enum)) parts.push(`${k} is one of ${p.enum.map(show).join(', ')}`);
  }
  return parts.length ? ` when ${parts.join(' and ')}` : '';
}

// Validates doc against the schema: [{path, message, keyword}], at most MAX_ERRORS,
// path a JSON pointer and message "path: what is wrong" as the server words it.
export function validate(root, doc) {
  const errors = [];
  walk(root, root, doc, [], errors, '');
  return errors.slice(0, MAX_ERRORS);
}

function err(errors, segs, keyword, text) {
  const path = pointer(segs);
  errors.push({ path, keyword, message: `${path || '/'}: ${text}` });
}

function walk(root, s, v, segs, errors, when) {
  if (errors.length >= MAX_ERRORS) return;
  if (s === true || s === undefined) return;
  if (s === false) { err(errors, segs, 'false', `not allowed here${when}`); return; }
  if (typeof s !== 'object' || s === null) return;
  if (s.$ref) walk(root, resolveRef(root, s.$ref), v, segs, errors, when);
  if (s.type !== undefined) {
    const types = Array.isArray(s.type) ? s.type : [s.type];
    if (!types.some((t) => hasType(v, t))) {
      err(errors, segs, 'type', `must be ${types.map((t) => (t === 'object' ? 'an object' : t === 'array' ? 'an array' : `a ${t}`)).join(' or ')}, got ${show(v)}`);
      return;
    }
  }
  if ('const' in s && JSON.stringify(s.const) !== JSON.stringify(v)) err(errors, segs, 'const', `must be ${show(s.const)}${when}, got ${show(v)}`);
  if (Array.isArray(s.enum) && !s.enum.some((e) => JSON.stringify(e) === JSON.stringify(v))) {
    const near = typeof v === 'string' ? closest(v, s.enum.filter((e) => typeof e === 'string')) : null;
    err(errors, segs, 'enum', `must be one of ${s.enum.map(show).join(', ')}${when}, got ${show(v)}${near ? ` (did you mean "${near}"?)` : ''}`);
  }
  if (typeof v === 'number') {
    const u = ''; // the server's words: the rule and the value (the unit is in the field's description)
    if (typeof s.minimum === 'number' && v < s.minimum) err(errors, segs, 'minimum', `must be >= ${s.minimum}${u}, got ${v}`);
    if (typeof s.maximum === 'number' && v > s.maximum) err(errors, segs, 'maximum', `must be <= ${s.maximum}${u}, got ${v}`);
    if (typeof s.exclusiveMinimum === 'number' && v <= s.exclusiveMinimum) err(errors, segs, 'exclusiveMinimum', `must be > ${s.exclusiveMinimum}${u}, got ${v}`);
    if (typeof s.exclusiveMaximum === 'number' && v >= s.exclusiveMaximum) err(errors, segs, 'exclusiveMaximum', `must be < ${s.exclusiveMaximum}${u}, got ${v}`);
  }
  if (typeof v === 'string') {
    const n = [...v].length;
    if (typeof s.minLength === 'number' && n < s.minLength) err(errors, segs, 'minLength', `must have at least ${s.minLength} characters, got ${n}`);
    if (typeof s.maxLength === 'number' && n > s.maxLength) err(errors, segs, 'maxLength', `must have at most ${s.maxLength} characters, got ${n}`);
  }
  if (Array.isArray(v)) {
    if (typeof s.minItems === 'number' && v.length < s.minItems) err(errors, segs, 'minItems', `needs at least ${s.minItems} entries, got ${v.length}`);
    if (typeof s.maxItems === 'number' && v.length > s.maxItems) err(errors, segs, 'maxItems', `takes at most ${s.maxItems} entries, got ${v.length}`);
    const pre = Array.isArray(s.prefixItems) ? s.prefixItems : [];
    v.forEach((x, i) => {
      if (i < pre.length) walk(root, pre[i], x, segs.concat(String(i)), errors, when);
      else if (s.items !== undefined) walk(root, s.items, x, segs.concat(String(i)), errors, when);
    });
  }
  if (v && typeof v === 'object' && !Array.isArray(v)) {
    for (const k of Array.isArray(s.required) ? s.required : []) if (!(k in v)) err(errors, segs, 'required', `needs the field '${k}'${when}`);
    if (s.dependentRequired && typeof s.dependentRequired === 'object') {
      for (const [k, needs] of Object.entries(s.dependentRequired)) {
        if (k in v) for (const n of needs) if (!(n in v)) err(errors, segs, 'dependentRequired', `needs the field '${n}' with '${k}'`);
      }
    }
    const props = s.properties && typeof s.properties === 'object' ? s.properties : {};
    for (const [k, x] of Object.entries(v)) {
      if (k in props) walk(root, props[k], x, segs.concat(k), errors, when);
      else if (s.additionalProperties === false) {
        const near = closest(k, Object.keys(props));
        err(errors, segs.concat(k), 'additionalProperties', `unknown field '${k}'${near ? ` (did you mean '${near}'?)` : ''}`);
      } else if (s.additionalProperties && typeof s.additionalProperties === 'object') walk(root, s.additionalProperties, x, segs.concat(k), errors, when);
    }
  }
  if (Array.isArray(s.allOf)) for (const sub of s.allOf) walk(root, sub, v, segs, errors, when);
  if (Array.isArray(s.anyOf)) alternatives(root, s.anyOf, v, segs, errors, when, false);
  if (Array.isArray(s.oneOf)) alternatives(root, s.oneOf, v, segs, errors, when, true);
  if (s.not !== undefined) {
    const e = [];
    walk(root, s.not, v, segs, e, '');
    if (!e.length) err(errors, segs, 'not', `must not be ${s.not && Array.isArray(s.not.enum) ? `one of ${s.not.enum.map(show).join(', ')}` : 'this'}${when}, got ${show(v)}`);
  }
  if (s.if !== undefined) {
    const e = [];
    walk(root, s.if, v, segs, e, '');
    const branch = e.length ? s.else : s.then;
    if (branch !== undefined) walk(root, branch, v, segs, errors, e.length ? when : `${when}${condition(s.if)}`);
  }
}

// oneOf / anyOf: valid when one (oneOf: exactly one) branch is. Otherwise the
// errors of the branch the value was most likely meant for: the one whose
// discriminating keywords (type, const, enum at this level) it satisfies, with the
// fewest errors.
function alternatives(root, branches, v, segs, errors, when, exactlyOne) {
  const here = pointer(segs);
  const results = branches.map((b) => { const e = []; walk(root, b, v, segs, e, when); return e; });
  const ok = results.filter((e) => !e.length).length;
  if (ok === 1 || (ok > 1 && !exactlyOne)) return;
  if (ok > 1) { err(errors, segs, 'oneOf', `matches more than one of its ${branches.length} alternatives`); return; }
  const score = (e) => {
    const top = e.filter((x) => (['type', 'const', 'enum'].includes(x.keyword) && (x.path === here || x.path.split('/').length === here.split('/').length + 1 && /const/.test(x.keyword)))).length;
    return top * 1000 + e.length;
  };
  let best = results[0];
  for (const e of results) if (score(e) < score(best)) best = e;
  const allTypes = results.every((e) => e.length === 1 && e[0].keyword === 'type' && e[0].path === here);
  if (allTypes) {
    const types = [...new Set(branches.map((b) => (b && typeof b === 'object' ? b.type : undefined)).flat().filter(Boolean))];
    err(errors, segs, 'type', `must be ${types.map((t) => (t === 'object' ? 'an object' : t === 'array' ? 'an array (a time table)' : `a ${t}`)).join(' or ')}, got ${show(v)}`);
    return;
  }
  for (const e of best) errors.push(e);
}

// ------------------------------------------------------------ completion

// The subschemas that apply at a place: $ref, allOf and if/then/else expanded
// against the document's value there (docValue), oneOf/anyOf branches that the
// value does not rule out by a discriminating const.
export function expand(root, s, docValue, out = [], depth = 0) {
  if (depth > 20 || s === true || s === undefined || s === null || typeof s !== 'object') return out;
  out.push(s);
  if (s.$ref) expand(root, resolveRef(root, s.$ref), docValue, out, depth + 1);
  for (const sub of Array.isArray(s.allOf) ? s.allOf : []) expand(root, sub, docValue, out, depth + 1);
  for (const k of ['oneOf', 'anyOf']) {
    if (!Array.isArray(s[k])) continue;
    const fits = s[k].filter((b) => !discriminatedOut(root, b, docValue));
    for (const b of fits) expand(root, b, docValue, out, depth + 1);
  }
  if (s.if !== undefined && docValue !== undefined) {
    const e = [];
    walk(root, s.if, docValue, [], e, '');
    const b = e.length ? s.else : s.then;
    if (b !== undefined) expand(root, b, docValue, out, depth + 1);
  }
  return out;
}

// Whether a branch cannot apply: the value has a member whose const the branch fixes
// otherwise (mechanism, type), or a type the branch does not allow.
function discriminatedOut(root, b, v) {
  const s = b && b.$ref ? resolveRef(root, b.$ref) : b;
  if (!s || typeof s !== 'object') return false;
  if (v !== undefined && s.type !== undefined && !(Array.isArray(s.type) ? s.type : [s.type]).some((t) => hasType(v, t))) return true;
  if (v && typeof v === 'object' && s.properties) {
    for (const [k, p] of Object.entries(s.properties)) if (p && typeof p === 'object' && 'const' in p && k in v && JSON.stringify(v[k]) !== JSON.stringify(p.const)) return true;
  }
  return false;
}

function valueAt(doc, segs) {
  let o = doc;
  for (const k of segs) {
    if (o === null || typeof o !== 'object' || !(k in o)) return undefined;
    o = o[k];
  }
  return o;
}

// The schemas for the value at segs (the document's own values steer the if/then
// and oneOf branches on the way).
export function schemasAt(root, doc, segs) {
  let cur = expand(root, root, doc);
  for (let i = 0; i < segs.length; i++) {
    const k = segs[i];
    const next = [];
    const v = valueAt(doc, segs.slice(0, i + 1));
    for (const s of cur) {
      let sub;
      if (s.properties && k in s.properties) sub = s.properties[k];
      else if (/^\d+$/.test(k) && Array.isArray(s.prefixItems) && s.prefixItems[Number(k)] !== undefined) sub = s.prefixItems[Number(k)];
      else if (/^\d+$/.test(k) && s.items !== undefined) sub = s.items;
      else if (s.additionalProperties && typeof s.additionalProperties === 'object' && !(s.properties && k in s.properties)) sub = s.additionalProperties;
      if (sub !== undefined && sub !== false) expand(root, sub, v, next);
    }
    cur = next;
  }
  return cur;
}

// Field names that may go in the object at segs: [{name, doc, type, unit, default}],
// those the object already has left out; `false` properties (not allowed in this
// mode) too.
// have: the names the object has (from the text being typed), else the document's.
export function fieldsAt(root, doc, segs, have) {
  if (!have) { const o = valueAt(doc, segs); have = o && typeof o === 'object' ? Object.keys(o) : []; }
  const out = new Map();
  const banned = new Set();
  for (const s of schemasAt(root, doc, segs)) {
    for (const [k, p] of Object.entries(s.properties || {})) {
      if (p === false) { banned.add(k); continue; }
      if (out.has(k)) { const o = out.get(k); if (!o.doc) Object.assign(o, describe(root, p)); continue; }
      out.set(k, { name: k, ...describe(root, p) });
    }
  }
  return [...out.values()].filter((f) => !banned.has(f.name) && !have.includes(f.name)).sort((a, b) => a.name.localeCompare(b.name));
}

function describe(root, p) {
  const all = expand(root, p, undefined);
  const pick = (k) => { for (const s of all) if (s[k] !== undefined) return s[k]; return undefined; };
  const types = [...new Set(all.map((s) => s.type).flat().filter(Boolean))];
  return { doc: pick('description') || '', type: types.join(' | '), unit: pick('x-unit'), default: pick('default') };
}

// Values that may go at segs: enum and const members, and true/false for a boolean.
export function valuesAt(root, doc, segs) {
  const out = [];
  const add = (v) => { if (!out.some((x) => JSON.stringify(x) === JSON.stringify(v))) out.push(v); };
  const parent = segs.slice(0, -1);
  // A discriminator (mechanism, type): the consts of the parent's branches, whatever
  // the document says now (that is what the user is changing).
  const key = segs[segs.length - 1];
  for (const s of schemasAt(root, valueAt(doc, parent) === undefined ? doc : stripAt(doc, segs), parent)) {
    for (const k of ['oneOf', 'anyOf']) {
      for (const b of Array.isArray(s[k]) ? s[k] : []) {
        const r = b && b.$ref ? resolveRef(root, b.$ref) : b;
        const p = r && r.properties && r.properties[key];
        if (p && typeof p === 'object' && 'const' in p) add(p.const);
      }
    }
  }
  for (const s of schemasAt(root, doc, segs)) {
    if (Array.isArray(s.enum)) s.enum.forEach(add);
    if ('const' in s) add(s.const);
    if (s.type === 'boolean') { add(true); add(false); }
  }
  return out;
}

// The document without the member at segs (so the branches it selects do not hide
// the alternatives).
function stripAt(doc, segs) {
  const copy = JSON.parse(JSON.stringify(doc));
  const o = valueAt(copy, segs.slice(0, -1));
  if (o && typeof o === 'object') delete o[segs[segs.length - 1]];
  return copy;
}

// Where the cursor is in JSON text: {kind: 'key', segs (the object's path), prefix,
// from, to} when a field name goes there, {kind: 'value', segs (the member's path),
// prefix, from, to} for a value, or null. from/to: the text range a completion
// replaces (the partial word, its quotes included).
export function contextAt(text, pos) {
  const stack = []; // {node: 'obj' | 'arr', key, index, expect: 'key' | 'colon' | 'value' | 'comma'}
  let i = 0;
  const top = () => stack[stack.length - 1];
  const segsOf = (withKey) => {
    const out = [];
    for (let k = 0; k < stack.length; k++) {
      const f = stack[k];
      const last = k === stack.length - 1;
      if (f.node === 'obj' && (!last || withKey) && f.key !== undefined) out.push(f.key);
      if (f.node === 'arr' && (!last || withKey)) out.push(String(f.index));
    }
    return out;
  };
  // The containers that enclose a value start as it ends.
  const valueDone = () => { const t = top(); if (t) t.expect = 'comma'; };
  while (i < pos) {
    const c = text[i];
    if (/\s/.test(c)) { i++; continue; }
    const t = top();
    if (c === '"') {
      const s0 = i;
      i++;
      while (i < text.length && text[i] !== '"') { if (text[i] === '\\') i++; i++; }
      if (i >= pos) {
        // The cursor is inside this string.
        const prefix = text.slice(s0 + 1, pos);
        let end = pos;
        while (end < text.length && text[end] !== '"' && text[end] !== '\n') end++;
        if (text[end] === '"') end++;
        if (t && t.node === 'obj' && (t.expect === 'key' || t.expect === 'comma')) {
          let to = end;
          const m = /^\s*:\s*/.exec(text.slice(to));
          if (m) to += m[0].length;
          return { kind: 'key', segs: segsOf(false), prefix, from: s0, to, have: t.keys };
        }
        return { kind: 'value', segs: segsOf(true), prefix, from: s0, to: end };
      }
      i++;
      const str = (() => { try { return JSON.parse(text.slice(s0, i)); } catch { return text.slice(s0 + 1, i - 1); } })();
      if (t && t.node === 'obj' && t.expect === 'key') { t.key = str; t.keys.push(str); t.expect = 'colon'; } else valueDone();
      continue;
    }
    if (c === '{') { if (t && t.node === 'arr') t.expect = 'value'; stack.push({ node: 'obj', expect: 'key', keys: [] }); i++; continue; }
    if (c === '[') { stack.push({ node: 'arr', index: 0, expect: 'value' }); i++; continue; }
    if (c === '}' || c === ']') { stack.pop(); valueDone(); i++; continue; }
    if (c === ':') { if (t) t.expect = 'value'; i++; continue; }
    if (c === ',') { if (t && t.node === 'obj') { t.expect = 'key'; t.key = undefined; } else if (t) { t.index++; t.expect = 'value'; } i++; continue; }
    // A bare word or number.
    const w0 = i;
    while (i < text.length && !/[\s,\]}:"]/.test(text[i])) i++;
    if (i >= pos) {
      const prefix = text.slice(w0, pos);
      let end = pos;
      while (end < text.length && !/[\s,\]}]/.test(text[end])) end++;
      if (t && t.node === 'obj' && t.expect === 'key') return { kind: 'key', segs: segsOf(false), prefix, from: w0, to: end, have: t.keys };
      return { kind: 'value', segs: segsOf(true), prefix, from: w0, to: end };
    }
    valueDone();
  }
  const t = top();
  if (!t) return null;
  if (t.node === 'obj' && t.expect === 'key') return { kind: 'key', segs: segsOf(false), prefix: '', from: pos, to: pos, have: t.keys };
  if (t.expect === 'value') return { kind: 'value', segs: segsOf(true), prefix: '', from: pos, to: pos };
  return null;
}
