#!/usr/bin/env node
// Browser tests of the documentation the server serves (GET /docs/NAME.md) as the
// dashboard shows it (web/docs.html, js/docs.js, js/docs-page.js):
// - "physics.md §3.3" lands on the section's heading, scrolled into view;
// - every link to the docs the dashboard makes (each bundled scenario's
//   description, each mechanism's and manoeuvre's, the page's own) resolves to an
//   existing document and heading;
// - a description's link opens the section in a new tab;
// - a document's raw HTML and javascript: links stay text (nothing runs);
// - an unknown document is said, not a blank page.
// Screenshots docs-1280.png and docs-1920.png.
//
//   node docs.test.mjs --tvsim build/server/tvsim --source . --out build/screenshots
// Prints "N passed, M failed" last and exits 1 on any failure.

import path from 'node:path';
import { runTests, openPage, waitFor, fail, OUT, TIME_SCALE } from './lib.mjs';

const tests = [];
const test = (name, fn) => tests.push({ name, fn });

async function openDoc(ctx, base, rel) {
  const page = await ctx.newPage();
  await page.goto(new URL(rel, base).href);
  await page.waitForSelector('body[data-ready="1"]', { timeout: 30000 * TIME_SCALE });
  return page;
}

test('physics.md §3.3 lands on its heading, in view', async ({ ctx, base }) => {
  for (const [w, h] of [[1280, 800], [1920, 1080]]) {
    const page = await openDoc(ctx, base, 'docs.html?doc=physics.md#sec-3-3');
    await page.setViewportSize({ width: w, height: h });
    await page.evaluate(() => window.dispatchEvent(new HashChangeEvent('hashchange'))); // again, at this size
    const t = await page.$eval('#sec-3-3', (a) => { const hd = a.closest('h1,h2,h3,h4,h5,h6'); const r = hd.getBoundingClientRect(); return { text: hd.textContent, top: r.top, vh: window.innerHeight }; });
    if (!/^3\.3 Reduced form/.test(t.text)) fail(`#sec-3-3 is in "${t.text}"`);
    if (!(t.top >= 0 && t.top < t.vh)) fail(`the section is not in view (top ${t.top} of ${t.vh})`);
    // The page renders the document's structure: tables, code, lists.
    const counts = await page.evaluate(() => ({ h: document.querySelectorAll('#doc h2, #doc h3').length, table: document.querySelectorAll('#doc table').length, li: document.querySelectorAll('#doc li').length }));
    if (counts.h < 20 || counts.table < 1 || counts.li < 5) fail(`physics.md rendered thin: ${JSON.stringify(counts)}`);
    const over = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
    if (over > 0) fail(`at ${w} px the docs page scrolls sideways by ${over} px`);
    await page.screenshot({ path: path.join(OUT, `docs-${w}.png`) });
    await page.close();
  }
});

test('every link to the docs the dashboard makes resolves to a document and heading', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  const links = new Set();
  const collect = async (sel) => { for (const h of await page.$$eval(sel, (as) => as.map((a) => a.getAttribute('href')))) links.add(h); };
  await collect('a[href^="docs.html"]');
  const names = await page.$$eval('#bundled-select option:not([disabled])', (o) => o.map((x) => x.value));
  for (const n of names) {
    await page.selectOption('#bundled-select', n);
    await collect('#bundled-desc a');
  }
  await page.check('input[name=source][value=builder]');
  for (const m of await page.$$eval('#b-mech option', (o) => o.map((x) => x.value))) { await page.selectOption('#b-mech', m); await collect('#b-mech-doc a'); }
  for (const m of await page.$$eval('#b-man option', (o) => o.map((x) => x.value))) { await page.selectOption('#b-man', m); await collect('#b-man-doc a'); }
  const sections = [...links].filter((l) => l.includes('#'));
  if (!sections.some((l) => l.endsWith('doc=physics.md#sec-3-3'))) fail(`no link to physics.md §3.3 among ${[...links].join(' ')}`);
  if (sections.length < 5) fail(`only ${sections.length} section links: ${sections.join(' ')}`);
  await page.close();
  const byDoc = new Map();
  for (const l of links) {
    const u = new URL(l, base);
    const doc = u.searchParams.get('doc') || 'README.md';
    if (!byDoc.has(doc)) byDoc.set(doc, new Set());
    if (u.hash) byDoc.get(doc).add(decodeURIComponent(u.hash.slice(1)));
  }
  const bad = [];
  for (const [doc, ids] of byDoc) {
    const p = await openDoc(ctx, base, `docs.html?doc=${encodeURIComponent(doc)}`);
    if ((await p.$eval('#doc', (m) => m.dataset.doc || '')) !== doc) bad.push(`${doc} (not served)`);
    for (const id of ids) if (!(await p.$(`[id="${id}"]`))) bad.push(`${doc}#${id}`);
    await p.close();
  }
  if (bad.length) fail(`links that do not resolve: ${bad.join(', ')}`);
});

test('a description\'s link opens its section in a new tab', async ({ ctx, base }) => {
  const page = await openPage(ctx, base);
  await page.selectOption('#bundled-select', 'ntu_vehicle_brake');
  const a = await page.waitForSelector('#bundled-desc a[href$="#sec-3-3"]', { timeout: 15000 * TIME_SCALE });
  const [tab] = await Promise.all([ctx.waitForEvent('page', { timeout: 30000 * TIME_SCALE }), a.click()]);
  await tab.waitForSelector('body[data-ready="1"]', { timeout: 30000 * TIME_SCALE });
  if (!/docs\.html\?doc=physics\.md#sec-3-3$/.test(tab.url())) fail(`the tab opened ${tab.url()}`);
  await waitFor(tab, () => { const h = document.getElementById('sec-3-3').closest('h3'); const r = h && h.getBoundingClientRect(); return r && r.top >= 0 && r.top < window.innerHeight; }, null, 'the section in view');
  // The dashboard's tab is still there, as it was.
  if ((await page.$eval('#bundled-select', (s) => s.value)) !== 'ntu_vehicle_brake') fail('the dashboard lost its state');
  await tab.close();
  await page.close();
});

test('a document\'s raw HTML and javascript: links stay text', async ({ ctx, base }) => {
  const page = await ctx.newPage();
  const evil = '# Evil\n\n<script>window.__ran = 1</script>\n\n<img src=x onerror="window.__ran = 2">\n\n[click](javascript:window.__ran=3) and [ok](physics.md#sec-3-3) and [web](https://example.org/)\n\n| a | <b onclick="x()">b</b> |\n|---|---|\n| `<i>` | c |\n';
  await page.route(/\/docs\/README\.md$/, (route) => route.fulfill({ status: 200, contentType: 'text/markdown; charset=utf-8', body: evil }));
  await page.goto(new URL('docs.html', base).href);
  await page.waitForSelector('body[data-ready="1"]', { timeout: 30000 * TIME_SCALE });
  const r = await page.evaluate(() => ({
    ran: window.__ran,
    tags: [...document.querySelectorAll('#doc script, #doc img, #doc b, #doc i, #doc [onclick], #doc [onerror]')].length,
    js: [...document.querySelectorAll('#doc a')].filter((a) => !/^(docs\.html\?|https:|#)/.test(a.getAttribute('href'))).map((a) => a.getAttribute('href')),
    text: document.getElementById('doc').textContent,
    ext: [...document.querySelectorAll('#doc a[href^="https:"]')].map((a) => a.rel),
  }));
  if (r.ran !== undefined) fail(`the document's HTML ran (${r.ran})`);
  if (r.tags) fail(`${r.tags} elements came from the document's HTML`);
  if (r.js.length) fail(`links other than the docs and http(s): ${r.js}`);
  if (!r.text.includes('<script>window.__ran = 1</script>') || !r.text.includes('<i>')) fail('the raw HTML is not shown as text');
  if (r.ext.length !== 1 || !/noopener/.test(r.ext[0])) fail(`the external link: ${JSON.stringify(r.ext)}`);
  await page.close();
});

test('an unknown document is said', async ({ ctx, base }) => {
  const page = await openDoc(ctx, base, 'docs.html?doc=nope.md');
  const msg = await page.$eval('#doc [role=alert]', (p) => p.textContent);
  if (!/no document "nope\.md"/.test(msg)) fail(`the page says "${msg}"`);
  await page.close();
});

runTests(tests);
