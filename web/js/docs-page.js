// docs.html: one document the server serves (GET /docs/NAME.md, ?doc=NAME.md,
// README.md by default) rendered by js/docs.js, its headings with anchors so that
// "physics.md §3.3" links (#sec-3-3) land on the section.

import { DOCS, parseMarkdown } from './docs.js';

const el = (tag, attrs = {}, ...kids) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null && v !== '') e.setAttribute(k, v);
  for (const k of kids) if (k !== null && k !== undefined) e.append(k);
  return e;
};

function inline(nodes) {
  const frag = document.createDocumentFragment();
  for (const n of nodes) {
    if (n.t === 'text') frag.append(document.createTextNode(n.v));
    else if (n.t === 'code') frag.append(el('code', {}, n.v));
    else if (n.t === 'strong') frag.append(el('strong', {}, inline(n.c)));
    else if (n.t === 'em') frag.append(el('em', { title: n.title }, inline(n.c)));
    else if (n.t === 'link') frag.append(el('a', n.external ? { href: n.href, rel: 'noopener noreferrer', target: '_blank' } : { href: n.href }, inline(n.c)));
  }
  return frag;
}

function blocks(list) {
  const frag = document.createDocumentFragment();
  for (const b of list) {
    if (b.t === 'h') {
      const h = el(`h${b.level}`, { id: b.id }, inline(b.inl));
      // The section's own anchor (sec-3-3) beside GitHub's (the heading's id).
      if (b.alt) h.prepend(el('span', { id: b.alt, class: 'anchor' }));
      h.append(' ', el('a', { href: `#${b.alt || b.id}`, class: 'hlink', 'aria-label': 'link to this section' }, '#'));
      frag.append(h);
    } else if (b.t === 'p') frag.append(el('p', {}, inline(b.inl)));
    else if (b.t === 'code') frag.append(el('pre', {}, el('code', { class: b.lang ? `lang-${b.lang}` : '' }, b.text)));
    else if (b.t === 'hr') frag.append(el('hr'));
    else if (b.t === 'quote') frag.append(el('blockquote', {}, blocks(b.blocks)));
    else if (b.t === 'ul' || b.t === 'ol') {
      const l = el(b.t, b.start && b.start !== 1 ? { start: String(b.start) } : {});
      for (const it of b.items) l.append(el('li', {}, blocks(it)));
      frag.append(l);
    } else if (b.t === 'table') {
      const cell = (tag, c, i) => el(tag, b.align[i] ? { style: `text-align:${b.align[i]}` } : {}, inline(c));
      const t = el('table', {}, el('thead', {}, el('tr', {}, ...b.head.map((c, i) => cell('th', c, i)))),
        el('tbody', {}, ...b.rows.map((r) => el('tr', {}, ...r.map((c, i) => cell('td', c, i))))));
      frag.append(el('div', { class: 'table-wrap' }, t));
    }
  }
  return frag;
}

function scrollToHash() {
  const id = decodeURIComponent(location.hash.slice(1));
  const t = id && document.getElementById(id);
  // The heading a section's anchor sits in, whole (its scroll-margin above it).
  if (t) (t.closest('h1, h2, h3, h4, h5, h6') || t).scrollIntoView();
  return !!t;
}

async function show() {
  const name = new URLSearchParams(location.search).get('doc') || 'README.md';
  const nav = document.getElementById('docs-nav');
  nav.textContent = '';
  const ul = el('ul');
  for (const d of DOCS) ul.append(el('li', {}, el('a', { href: `?doc=${encodeURIComponent(d)}`, 'aria-current': d === name ? 'page' : null }, d.replace(/\.md$/, ''))));
  nav.append(ul);
  const main = document.getElementById('doc');
  if (!DOCS.includes(name)) {
    main.textContent = '';
    main.append(el('p', { class: 'field-error', role: 'alert' }, `There is no document "${name}"; the documents are listed on the left.`));
    document.body.dataset.ready = '1';
    return;
  }
  let text;
  try {
    const r = await fetch(`/docs/${encodeURIComponent(name)}`);
    if (!r.ok) throw new Error(`GET /docs/${name}: HTTP ${r.status}`);
    text = await r.text();
  } catch (e) {
    main.textContent = '';
    main.append(el('p', { class: 'field-error', role: 'alert' }, `This server did not send the document: ${e.message}`));
    document.body.dataset.ready = '1';
    return;
  }
  main.textContent = '';
  main.append(blocks(parseMarkdown(text)));
  document.title = `${name} - TVSim documentation`;
  main.dataset.doc = name;
  scrollToHash();
  document.body.dataset.ready = '1';
}

window.addEventListener('hashchange', scrollToHash);
show();
