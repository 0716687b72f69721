// The scenario JSON editor: a textarea with a line gutter; errors shown on their
// line (highlight, message, gutter mark, the field selected); checked against the
// scenario schema (GET /api/v1/schemas/scenario.json, js/schema.js) as you type
// and before anything is sent; completion of field names and enum values at the
// cursor (Ctrl+Space, or as a field name is typed); "Validate" over
// POST /api/v1/validate.

import { $, el, getJSON } from './dom.js';
import { locatePointer, syntaxLine } from './scenario.js';
import { validate, contextAt, fieldsAt, valuesAt } from './schema.js';

const LINE_PX = 18, PAD_PX = 6, PAD_X = 8; // the textarea's line height and padding (dashboard.css)
const CHECK_MS = 300;                      // the schema check runs this long after the last key
const MAX_OPTIONS = 60;

export function initEditor(app = {}) {
  const ta = $('json-editor');
  let lastDoc = {};   // the last text that parsed: what completion reads the branches from
  let checkTimer = null;
  let edits = 0;      // the user's edits (input events): a late fill must not replace them
  const sync = () => {
    const lines = ta.value.split('\n').length;
    const g = $('json-gutter');
    if (g.childElementCount !== lines) {
      g.textContent = '';
      for (let i = 1; i <= lines; i++) g.append(el('div', { text: String(i), 'data-line': String(i - 1) }));
    }
    g.scrollTop = ta.scrollTop;
    $('json-hl').style.transform = `translate(${-ta.scrollLeft}px, ${-ta.scrollTop}px)`;
    $('json-msg').style.transform = `translate(0, ${-ta.scrollTop}px)`;
  };
  ta.addEventListener('input', () => { edits++; sync(); scheduleCheck(); });
  ta.addEventListener('scroll', () => { sync(); closeList(); });
  // Tab leaves the editor (keyboard users must be able to get out); indent with spaces.
  sync();

  function clearError() {
    $('json-hl').textContent = '';
    $('json-msg').textContent = '';
    $('json-status').textContent = '';
    $('json-status').classList.remove('field-error');
    delete $('json-status').dataset.path;
    delete $('json-status').dataset.line;
    delete $('json-status').dataset.count;
    ta.removeAttribute('aria-invalid');
    for (const g of $('json-gutter').querySelectorAll('.bad')) g.classList.remove('bad');
  }

  function set(text) {
    ta.value = text;
    clearError();
    sync();
    scheduleCheck();
  }

  // Marks errors [{line, message, path, loc}] on their lines; the first in the
  // status line. select: put the caret on the first one's field.
  function markErrors(list, select) {
    clearError();
    if (!list.length) return;
    const seen = new Set();
    for (const e of list) {
      $('json-hl').append(el('div', { class: 'hl-line', style: `top:${PAD_PX + e.line * LINE_PX}px` }));
      const g = $('json-gutter').querySelector(`[data-line="${e.line}"]`);
      if (g) { g.classList.add('bad'); g.title = e.message; }
      if (seen.has(e.line)) continue; // one message a line, under it
      seen.add(e.line);
      const msg = el('div', { class: 'hl-msg', role: list.length === 1 || e === list[0] ? 'alert' : null, 'data-path': e.path, 'data-line': String(e.line), text: e.message });
      msg.style.top = `${PAD_PX + (e.line + 1) * LINE_PX}px`;
      $('json-msg').append(msg);
    }
    ta.setAttribute('aria-invalid', 'true');
    const first = list[0];
    const st = $('json-status');
    st.textContent = `Line ${first.line + 1}: ${first.message}${list.length > 1 ? ` (and ${list.length - 1} more)` : ''}`;
    st.classList.add('field-error');
    st.dataset.path = first.path;
    st.dataset.line = String(first.line);
    st.dataset.count = String(list.length);
    if (select) {
      // Put the caret on the field and scroll it into view.
      const start = first.loc ? first.loc.start : ta.value.split('\n').slice(0, first.line).join('\n').length + (first.line ? 1 : 0);
      const end = first.loc ? first.loc.end : start;
      ta.focus();
      ta.setSelectionRange(start, end);
      ta.scrollTop = Math.max(0, first.line * LINE_PX - ta.clientHeight / 3);
    }
    sync();
  }

  function showError(line, message, path, loc) { markErrors([{ line, message, path, loc }], true); }

  // A validation error at the field its JSON pointer names.
  function showPathError(path, message) {
    const loc = locatePointer(ta.value, path);
    showError(loc.line, message, path, loc);
  }

  // The editor's text against JSON and the schema: [] or the errors at their lines.
  function problems() {
    const text = ta.value;
    let doc;
    try { doc = JSON.parse(text); } catch (err) {
      return [{ line: syntaxLine(text, err.message), message: `invalid JSON: ${err.message}`, path: '' }];
    }
    lastDoc = doc;
    if (!app.schema) return [];
    return validate(app.schema, doc).map((e) => { const loc = locatePointer(text, e.path); return { line: loc.line, message: e.message, path: e.path, loc }; });
  }

  // As you type: mark what the schema says, quietly (no caret moves).
  function check() {
    checkTimer = null;
    if (!ta.value.trim()) { clearError(); return []; }
    const list = problems();
    markErrors(list, false);
    if (!list.length && app.schema) $('json-status').textContent = 'Valid against the scenario schema.';
    return list;
  }
  function scheduleCheck() {
    clearTimeout(checkTimer);
    checkTimer = setTimeout(check, CHECK_MS);
  }

  // Before a scenario is sent: its problems marked, the first one selected; true
  // when there are none (the server still validates: the schema cannot state
  // every rule, docs/scenario.md).
  function checkBeforeSend() {
    clearTimeout(checkTimer);
    const list = problems();
    if (list.length) {
      markErrors(list, true);
      $('json-status').textContent = `Not sent: ${list.length} problem${list.length > 1 ? 's' : ''} against the scenario schema. Line ${list[0].line + 1}: ${list[0].message}`;
    }
    return !list.length;
  }

  async function validateOnServer() {
    if (!checkBeforeSend()) return;
    clearError();
    const text = ta.value;
    const r = await getJSON('/api/v1/validate', { method: 'POST', headers: { 'content-type': 'application/json' }, body: text });
    if (r.ok) {
      $('json-status').textContent = `Valid: ${r.body.name} (${r.body.mode || 'vehicle'}, ${r.body.duration} s).`;
      return;
    }
    const err = (r.body && r.body.error) || { message: `HTTP ${r.status}`, path: '' };
    if (err.path) showPathError(err.path, err.message);
    else showError(syntaxLine(text, err.message), err.message, '');
  }

  // ------------------------------------------------------------ completion
  const list = $('json-complete');
  let options = [], active = 0, ctx = null;

  function closeList() {
    list.hidden = true;
    list.textContent = '';
    options = [];
    ctx = null;
    ta.setAttribute('aria-expanded', 'false');
    ta.removeAttribute('aria-activedescendant');
  }

  function charWidth() {
    const c = document.createElement('canvas').getContext('2d');
    c.font = getComputedStyle(ta).font;
    return c.measureText('0').width || 7.2;
  }

  // Opens (or refreshes) the list for the cursor; force: even with nothing typed.
  function openList(force) {
    if (!app.schema) { closeList(); return; }
    const pos = ta.selectionStart;
    const c = contextAt(ta.value, pos);
    if (!c || (!force && c.kind !== 'key')) { closeList(); return; }
    let doc = lastDoc;
    try { doc = JSON.parse(ta.value); } catch { /* the last text that parsed */ }
    const prefix = c.prefix.replace(/^"/, '').toLowerCase();
    let opts;
    if (c.kind === 'key') {
      opts = fieldsAt(app.schema, doc, c.segs, c.have).map((f) => ({ label: f.name, detail: [f.type, f.unit && f.unit !== '1' ? f.unit : '', f.default !== undefined ? `default ${JSON.stringify(f.default)}` : ''].filter(Boolean).join(', '), doc: f.doc, insert: `"${f.name}": ` }));
    } else {
      opts = valuesAt(app.schema, doc, c.segs).map((v) => ({ label: JSON.stringify(v), detail: typeof v, doc: '', insert: JSON.stringify(v) }));
    }
    opts = opts.filter((o) => o.label.replace(/^"/, '').toLowerCase().startsWith(prefix)).slice(0, MAX_OPTIONS);
    if (!opts.length) { closeList(); return; }
    options = opts;
    ctx = c;
    active = 0;
    list.textContent = '';
    opts.forEach((o, i) => {
      const li = el('li', { role: 'option', id: `json-opt-${i}`, 'aria-selected': String(i === 0), 'data-value': o.label, title: o.doc },
        el('span', { class: 'opt-label', text: o.label }), el('span', { class: 'opt-detail', text: o.detail }));
      li.addEventListener('mousedown', (e) => { e.preventDefault(); accept(i); });
      list.append(li);
    });
    const before = ta.value.slice(0, c.from);
    const line = before.split('\n').length - 1;
    const col = before.length - before.lastIndexOf('\n') - 1;
    list.style.top = `${PAD_PX + (line + 1) * LINE_PX - ta.scrollTop}px`;
    list.style.left = `${Math.max(0, Math.min(PAD_X + col * charWidth() - ta.scrollLeft, ta.clientWidth - 260))}px`;
    list.hidden = false;
    ta.setAttribute('aria-expanded', 'true');
    ta.setAttribute('aria-activedescendant', 'json-opt-0');
  }

  function move(d) {
    if (!options.length) return;
    list.children[active].setAttribute('aria-selected', 'false');
    active = (active + d + options.length) % options.length;
    const li = list.children[active];
    li.setAttribute('aria-selected', 'true');
    li.scrollIntoView({ block: 'nearest' });
    ta.setAttribute('aria-activedescendant', li.id);
  }

  function accept(i) {
    const o = options[i];
    if (!o || !ctx) return;
    ta.setRangeText(o.insert, ctx.from, ctx.to, 'end');
    closeList();
    ta.focus();
    ta.dispatchEvent(new Event('input'));
  }

  ta.setAttribute('role', 'combobox');
  ta.setAttribute('aria-autocomplete', 'list');
  ta.setAttribute('aria-controls', 'json-complete');
  ta.setAttribute('aria-expanded', 'false');
  ta.setAttribute('aria-multiline', 'true');
  ta.addEventListener('keydown', (e) => {
    if ((e.ctrlKey || e.metaKey) && (e.key === ' ' || e.code === 'Space')) { e.preventDefault(); openList(true); return; }
    if (list.hidden) return;
    if (e.key === 'ArrowDown') { e.preventDefault(); move(1); } else if (e.key === 'ArrowUp') { e.preventDefault(); move(-1); } else if (e.key === 'Enter' || e.key === 'Tab') { e.preventDefault(); accept(active); } else if (e.key === 'Escape') { e.preventDefault(); closeList(); }
  });
  // Typing a field name (a letter after its opening quote) opens the list; other
  // typing refreshes or closes an open one.
  ta.addEventListener('input', (e) => {
    if (!list.hidden) { openList(ctx && ctx.kind === 'value'); return; }
    if (e.inputType === 'insertText' && /^["\w]$/.test(e.data || '')) openList(false);
  });
  ta.addEventListener('blur', () => closeList());
  ta.addEventListener('click', () => closeList());

  $('json-validate').addEventListener('click', validateOnServer);
  return { text: () => ta.value, edits: () => edits, set, clearError, showError, showPathError, validate: validateOnServer, checkBeforeSend, check };
}
