// Small DOM and fetch helpers shared by the dashboard's views.

import { docRefs, docHref } from './docs.js';

export const $ = (id) => document.getElementById(id);

// fetch() that also parses the body: {ok, status, body} (body: JSON, text or null).
export async function getJSON(url, opts) {
  const r = await fetch(url, opts);
  const text = await r.text();
  let body;
  try { body = text ? JSON.parse(text) : null; } catch { body = text; }
  return { ok: r.ok, status: r.status, body };
}

// el('p', {class, text, onclick, ...attributes}, ...children)
export function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === 'class') e.className = v;
    else if (k === 'text') e.textContent = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v === true ? '' : v);
  }
  for (const kid of kids) if (kid !== null && kid !== undefined) e.append(kid);
  return e;
}

export function clearFieldErrors(root) {
  for (const e of root.querySelectorAll('.field-error.dyn')) e.remove();
  for (const e of root.querySelectorAll('[aria-invalid=true]')) {
    e.removeAttribute('aria-invalid');
    e.removeAttribute('aria-errormessage');
  }
}

let errSeq = 0;
// A validation message beside its input, which it describes.
export function showFieldError(input, message, path) {
  input.setAttribute('aria-invalid', 'true');
  const id = `ferr-${++errSeq}`;
  const p = el('p', { class: 'field-error dyn', id, role: 'alert', 'data-path': path, text: message });
  input.setAttribute('aria-errormessage', id);
  input.setAttribute('aria-describedby', id);
  input.insertAdjacentElement('afterend', p);
  return p;
}

export function showFormError(box, message) {
  box.textContent = message;
  box.hidden = !message;
}

// Puts text in parent with its references to the served documentation
// ("physics.md §3.3") as links to docs.html (js/docs.js), opening in a new tab so
// the dashboard's state stays.
export function setTextWithDocLinks(parent, text) {
  parent.textContent = '';
  for (const p of docRefs(text)) {
    if (p.doc) parent.append(el('a', { href: docHref(p.doc, p.section), target: '_blank', class: 'doc-ref', text: p.text }));
    else parent.append(document.createTextNode(p.text));
  }
}
