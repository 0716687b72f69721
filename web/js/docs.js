// The documentation the server serves (GET /docs/NAME.md, compiled in from docs/):
// references such as "physics.md §3.3" in descriptions become links to the page
// docs.html?doc=physics.md#sec-3-3, and a small, safe Markdown reader renders the
// documents there. Pure functions (no DOM): js/docs-page.js builds the page.
//
// Safe: the Markdown becomes a tree of a few node kinds; raw HTML in a document is
// text, and only http(s) links and links to the served documents are links.

// The documents the server serves (docs/*.md; browser.modules checks the list).
export const DOCS = ['README.md', 'api.md', 'cli.md', 'deploy.md', 'design.md', 'golden.md', 'kpi.md',
  'outputs.md', 'physics.md', 'protocol.md', 'report.md', 'rest.md', 'scenario.md', 'security.md', 'tyres.md'];

export const DOCS_PAGE = 'docs.html';

// A section number at the start of a heading ("3.3", "1b", "2.4", "1." ), or null.
const SECTION_RE = /^([0-9]+[a-z]?(?:\.[0-9]+)*)\.?(?=\s|$)/;

// The anchor of a numbered section: "3.3" -> "sec-3-3".
export const sectionAnchor = (num) => `sec-${String(num).replace(/\./g, '-')}`;

// GitHub's anchor for a heading: lower case, punctuation dropped, spaces to '-'.
export function slug(text) {
  return text.toLowerCase().trim().replace(/[^\p{L}\p{N}\s_-]/gu, '').replace(/\s/g, '-');
}

// The link for a document and, optionally, a section number.
export function docHref(doc, section) {
  return `${DOCS_PAGE}?doc=${encodeURIComponent(doc)}${section ? `#${sectionAnchor(section)}` : ''}`;
}

// "physics.md §3.3", "physics.md §1, §1b", "physics.md (§4.6 and §5)" are references;
// a "§5" not after a document's name is a paper's section and stays text.
const NUM = '[0-9]+[a-z]?(?:\\.[0-9]+)*';
const REF_RE = new RegExp(`\\b([A-Za-z0-9_-]+\\.md)((?:\\s*§\\s*${NUM})(?:(?:,\\s*|\\s+and\\s+|\\s+or\\s+|/)§\\s*${NUM})*)?`, 'g');

// Splits text into [{text}] and [{text, doc, section}] pieces (section may be null).
// Only the served documents are linked.
export function docRefs(text) {
  const out = [];
  let last = 0;
  const s = String(text || '');
  for (const m of s.matchAll(REF_RE)) {
    const doc = m[1];
    if (!DOCS.includes(doc)) continue;
    if (m.index > last) out.push({ text: s.slice(last, m.index) });
    const secs = m[2] || '';
    if (!secs) {
      out.push({ text: doc, doc, section: null });
    } else {
      // "physics.md §3.3": the name and the first number are one link; each further
      // "§n" its own.
      const parts = [...secs.matchAll(new RegExp(`§\\s*(${NUM})`, 'g'))];
      const firstEnd = parts[0].index + parts[0][0].length;
      out.push({ text: doc + secs.slice(0, firstEnd), doc, section: parts[0][1] });
      let at = firstEnd;
      for (const p of parts.slice(1)) {
        if (p.index > at) out.push({ text: secs.slice(at, p.index) });
        out.push({ text: p[0], doc, section: p[1] });
        at = p.index + p[0].length;
      }
      if (at < secs.length) out.push({ text: secs.slice(at) });
    }
    last = m.index + m[0].length;
  }
  if (last < s.length) out.push({ text: s.slice(last) });
  return out;
}

// ------------------------------------------------------------------ Markdown

// Where a link in a document goes: {href, external} or null (shown as text): the
// served documents (NAME.md[#frag]) open in the docs page, http(s) in a new tab,
// anything else (../README.md, javascript:) is not a link.
export function linkTarget(url) {
  const u = String(url || '').trim();
  if (/^https?:\/\//i.test(u)) return { href: u, external: true };
  if (u.startsWith('#')) return { href: u, external: false };
  const m = /^(?:\.\/)?([A-Za-z0-9_-]+\.md)(#[A-Za-z0-9_-]*)?$/.exec(u);
  if (m && DOCS.includes(m[1])) return { href: `${DOCS_PAGE}?doc=${encodeURIComponent(m[1])}${m[2] || ''}`, external: false };
  return null;
}

// Inline Markdown: `code`, **strong**, *em* / _em_, [text](url), <https://...>, and
// document references in plain text. Returns nodes {t:'text'|'code'|'strong'|'em'|'link'}.
export function parseInline(src) {
  const out = [];
  const text = (v) => {
    for (const p of docRefs(v)) {
      if (p.doc) out.push({ t: 'link', href: docHref(p.doc, p.section), external: false, c: [{ t: 'text', v: p.text }] });
      else if (p.text) out.push({ t: 'text', v: p.text });
    }
  };
  let i = 0, buf = '';
  const flush = () => { if (buf) { text(buf); buf = ''; } };
  while (i < src.length) {
    const ch = src[i];
    if (ch === '\\' && i + 1 < src.length && /[\\`*_[\]()#+\-.!|<>~]/.test(src[i + 1])) { buf += src[i + 1]; i += 2; continue; }
    if (ch === '`') {
      let n = 1;
      while (src[i + n] === '`') n++;
      const fence = '`'.repeat(n);
      const end = src.indexOf(fence, i + n);
      if (end > 0) { flush(); out.push({ t: 'code', v: src.slice(i + n, end).replace(/^ (.*) $/, '$1') }); i = end + n; continue; }
    }
    if ((ch === '*' || ch === '_') && src[i + 1] === ch) {
      const end = src.indexOf(ch + ch, i + 2);
      if (end > i + 2) { flush(); out.push({ t: 'strong', c: parseInline(src.slice(i + 2, end)) }); i = end + 2; continue; }
    }
    if ((ch === '*' || ch === '_') && src[i + 1] && src[i + 1] !== ' ' && (ch === '*' || i === 0 || /[\s(]/.test(src[i - 1]))) {
      let end = i + 1;
      while ((end = src.indexOf(ch, end)) > 0 && (src[end - 1] === ' ' || (ch === '_' && /\w/.test(src[end + 1] || '')))) end++;
      if (end > i + 1) { flush(); out.push({ t: 'em', c: parseInline(src.slice(i + 1, end)) }); i = end + 1; continue; }
    }
    if (ch === '[') {
      const m = /^\[((?:[^\][]|\[[^\]]*\])*)\]\(([^()\s]*(?:\([^()]*\))?[^()\s]*)(?:\s+"[^"]*")?\)/.exec(src.slice(i));
      if (m) {
        flush();
        const target = linkTarget(m[2]);
        const kids = parseInline(m[1]).map((k) => (k.t === 'link' ? { t: 'text', v: plainText([k]) } : k));
        out.push(target ? { t: 'link', href: target.href, external: target.external, c: kids } : { t: 'em', c: kids, title: m[2] });
        i += m[0].length;
        continue;
      }
    }
    if (ch === '<') {
      const m = /^<(https?:\/\/[^>\s]+)>/.exec(src.slice(i));
      if (m) { flush(); out.push({ t: 'link', href: m[1], external: true, c: [{ t: 'text', v: m[1] }] }); i += m[0].length; continue; }
    }
    buf += ch;
    i++;
  }
  flush();
  return out;
}

export function plainText(nodes) {
  return nodes.map((n) => (n.t === 'text' || n.t === 'code' ? n.v : plainText(n.c || []))).join('');
}

const splitRow = (line) => {
  let s = line.trim();
  if (s.startsWith('|')) s = s.slice(1);
  if (s.endsWith('|') && !s.endsWith('\\|')) s = s.slice(0, -1);
  const cells = [];
  let cur = '', code = false;
  for (let i = 0; i < s.length; i++) {
    if (s[i] === '\\' && s[i + 1] === '|') { cur += '|'; i++; continue; }
    if (s[i] === '`') code = !code;
    if (s[i] === '|' && !code) { cells.push(cur.trim()); cur = ''; continue; }
    cur += s[i];
  }
  cells.push(cur.trim());
  return cells;
};

const LIST_RE = /^(\s*)([-*+]|[0-9]+[.)])\s+(.*)$/;

// Block Markdown: ATX headings, paragraphs, fenced code, lists (nested by indent),
// tables, block quotes, rules. ids: the anchors already used in this document
// (headings get GitHub's anchors, numbered ones also sec-N).
export function parseMarkdown(md, ids = new Map()) {
  const lines = String(md).replace(/\r\n?/g, '\n').split('\n');
  const blocks = [];
  let i = 0;
  const uniq = (base) => {
    const n = ids.get(base) || 0;
    ids.set(base, n + 1);
    return n ? `${base}-${n}` : base;
  };
  while (i < lines.length) {
    const line = lines[i];
    if (!line.trim()) { i++; continue; }
    let m;
    if ((m = /^\s{0,3}(`{3,}|~{3,})\s*([\w+-]*)/.exec(line))) {
      const fence = m[1];
      const body = [];
      i++;
      while (i < lines.length && !lines[i].trim().startsWith(fence)) body.push(lines[i++]);
      i++;
      blocks.push({ t: 'code', text: body.join('\n'), lang: m[2] || '' });
      continue;
    }
    if ((m = /^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$/.exec(line))) {
      const inl = parseInline(m[2]);
      const txt = plainText(inl);
      const num = SECTION_RE.exec(txt);
      const id = uniq(slug(txt));
      blocks.push({ t: 'h', level: m[1].length, id, section: num ? num[1] : null, alt: num ? sectionAnchor(num[1]) : null, inl });
      i++;
      continue;
    }
    if (/^\s{0,3}([-*_])(\s*\1){2,}\s*$/.test(line)) { blocks.push({ t: 'hr' }); i++; continue; }
    if (/^\s{0,3}>/.test(line)) {
      const body = [];
      while (i < lines.length && /^\s{0,3}>/.test(lines[i])) body.push(lines[i++].replace(/^\s{0,3}>\s?/, ''));
      blocks.push({ t: 'quote', blocks: parseMarkdown(body.join('\n'), ids) });
      continue;
    }
    if (line.includes('|') && i + 1 < lines.length && /^\s*\|?\s*:?-+:?\s*(\|\s*:?-+:?\s*)*\|?\s*$/.test(lines[i + 1])) {
      const head = splitRow(line).map(parseInline);
      const align = splitRow(lines[i + 1]).map((c) => (c.endsWith(':') ? (c.startsWith(':') ? 'center' : 'right') : ''));
      i += 2;
      const rows = [];
      while (i < lines.length && lines[i].includes('|') && lines[i].trim()) rows.push(splitRow(lines[i++]).map(parseInline));
      blocks.push({ t: 'table', head, align, rows });
      continue;
    }
    if ((m = LIST_RE.exec(line))) {
      const base = m[1].length;
      const ordered = /[0-9]/.test(m[2]);
      const items = [];
      while (i < lines.length) {
        const lm = LIST_RE.exec(lines[i]);
        if (lm && lm[1].length === base && /[0-9]/.test(lm[2]) === ordered) {
          const body = [lm[3]];
          const indent = base + lm[2].length + 1;
          i++;
          // The item's further lines: indented, or a lazy continuation of its text.
          while (i < lines.length) {
            const l = lines[i];
            if (!l.trim()) {
              const next = lines[i + 1];
              if (next !== undefined && next.trim() && /^\s*/.exec(next)[0].length > base) { body.push(''); i++; continue; }
              break;
            }
            const ind = /^\s*/.exec(l)[0].length;
            const isItem = LIST_RE.test(l);
            if (ind > base) { body.push(l.slice(Math.min(ind, indent))); i++; continue; }
            if (!isItem && !/^\s*(#|```|>|\|)/.test(l) && body[body.length - 1] !== '') { body.push(l.trim()); i++; continue; }
            break;
          }
          items.push(parseMarkdown(body.join('\n'), ids));
          continue;
        }
        break;
      }
      blocks.push({ t: ordered ? 'ol' : 'ul', start: ordered ? parseInt(m[2], 10) : null, items });
      continue;
    }
    // A paragraph: until a blank line or the start of another block.
    const para = [];
    while (i < lines.length && lines[i].trim() && !(para.length && (/^\s{0,3}(#{1,6}\s|```|~~~|>)/.test(lines[i]) || LIST_RE.test(lines[i])))) para.push(lines[i++].trim());
    blocks.push({ t: 'p', inl: parseInline(para.join('\n')) });
  }
  return blocks;
}

// The headings of a document: [{level, id, alt, section, text}] (the contents and the tests).
export function headings(blocks, out = []) {
  for (const b of blocks) {
    if (b.t === 'h') out.push({ level: b.level, id: b.id, alt: b.alt, section: b.section, text: plainText(b.inl) });
    else if (b.t === 'quote') headings(b.blocks, out);
    else if (b.t === 'ul' || b.t === 'ol') for (const it of b.items) headings(it, out);
  }
  return out;
}
