// The scenario JSON editor: a textarea with a line gutter, the error of a field
// shown on its line (highlight, message, gutter mark, the field selected), and
// "Validate" over POST /api/v1/validate.

import { $, el, getJSON } from './dom.js';
import { locatePointer, syntaxLine } from './scenario.js';

const LINE_PX = 18, PAD_PX = 6; // the textarea's line height and padding (dashboard.css)

export function initEditor() {
  const ta = $('json-editor');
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
  ta.addEventListener('input', () => { sync(); });
  ta.addEventListener('scroll', sync);
  // Tab leaves the editor (keyboard users must be able to get out); indent with spaces.
  sync();

  function clearError() {
    $('json-hl').textContent = '';
    $('json-msg').textContent = '';
    $('json-status').textContent = '';
    $('json-status').classList.remove('field-error');
    ta.removeAttribute('aria-invalid');
    for (const g of $('json-gutter').querySelectorAll('.bad')) g.classList.remove('bad');
  }

  function set(text) {
    ta.value = text;
    clearError();
    sync();
  }

  function showError(line, message, path, loc) {
    clearError();
    const hl = $('json-hl');
    hl.append(el('div', { class: 'hl-line', style: `top:${PAD_PX + line * LINE_PX}px` }));
    const msg = el('div', { class: 'hl-msg', role: 'alert', 'data-path': path, 'data-line': String(line), text: message });
    msg.style.top = `${PAD_PX + (line + 1) * LINE_PX}px`;
    $('json-msg').append(msg);
    const g = $('json-gutter').querySelector(`[data-line="${line}"]`);
    if (g) g.classList.add('bad');
    ta.setAttribute('aria-invalid', 'true');
    const st = $('json-status');
    st.textContent = `Line ${line + 1}: ${message}`;
    st.classList.add('field-error');
    st.dataset.path = path;
    st.dataset.line = String(line);
    // Put the caret on the field and scroll it into view.
    const start = loc ? loc.start : ta.value.split('\n').slice(0, line).join('\n').length + (line ? 1 : 0);
    const end = loc ? loc.end : start;
    ta.focus();
    ta.setSelectionRange(start, end);
    ta.scrollTop = Math.max(0, line * LINE_PX - ta.clientHeight / 3);
    sync();
  }

  // A validation error at the field its JSON pointer names.
  function showPathError(path, message) {
    const loc = locatePointer(ta.value, path);
    showError(loc.line, message, path, loc);
  }

  async function validate() {
    clearError();
    const text = ta.value;
    const r = await getJSON('/api/v1/validate', { method: 'POST', headers: { 'content-type': 'application/json' }, body: text });
    if (r.ok) {
      $('json-status').textContent = `Valid: ${r.body.name} (${r.body.mode}, ${r.body.duration} s).`;
      return;
    }
    const err = (r.body && r.body.error) || { message: `HTTP ${r.status}`, path: '' };
    if (err.path) showPathError(err.path, err.message);
    else showError(syntaxLine(text, err.message), err.message, '');
  }

  $('json-validate').addEventListener('click', validate);
  return { text: () => ta.value, set, clearError, showError, showPathError, validate };
}
