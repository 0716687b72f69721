// The page's layout, kept across reloads in localStorage, every key under the
// one namespace `tvsim.layout.`:
//
//   tvsim.layout.tab      the selected tab ("start", "live", "compare", ...), shown
//                         again when the page is reloaded (a fresh visit opens on Start)
//   tvsim.layout.live     the Live view's plots: {order: [plot ids], hidden: [ids],
//                         large: [ids], window: seconds (0: all kept), any: channel}
//   tvsim.layout.compare  Compare's channels: {channels: [four names], all: bool}
//
// Each value is JSON; one that does not parse or has the wrong shape is ignored
// (the defaults apply), so a stale or hand-edited entry can never break the page.
// Plots are named by their definition's id (js/plots.js PLOT_DEFS, "any"): a plot
// the saved order does not know (a later version's) comes after the known ones.

import { $, el } from './dom.js';

export const LAYOUT_PREFIX = 'tvsim.layout.';
const WINDOWS = [5, 10, 30, 60, 0];
const LARGE_HEIGHT = 340;

const isStrList = (v) => Array.isArray(v) && v.every((x) => typeof x === 'string');

export function loadLayout(name) {
  try {
    const text = globalThis.localStorage && globalThis.localStorage.getItem(LAYOUT_PREFIX + name);
    return text ? JSON.parse(text) : null;
  } catch { return null; }
}

export function saveLayout(name, value) {
  try { globalThis.localStorage && globalThis.localStorage.setItem(LAYOUT_PREFIX + name, JSON.stringify(value)); } catch { /* storage full or off */ }
}

export function clearLayout() {
  try {
    const ls = globalThis.localStorage;
    if (!ls) return;
    for (const k of Object.keys(ls)) if (k.startsWith(LAYOUT_PREFIX)) ls.removeItem(k);
  } catch { /* storage off */ }
}

// The Live layout from storage, every member checked (pure: tests call it).
export function liveLayout(v) {
  const out = { order: [], hidden: [], large: [], window: null, any: null };
  if (!v || typeof v !== 'object' || Array.isArray(v)) return out;
  if (isStrList(v.order)) out.order = [...new Set(v.order)];
  if (isStrList(v.hidden)) out.hidden = [...new Set(v.hidden)];
  if (isStrList(v.large)) out.large = [...new Set(v.large)];
  if (WINDOWS.includes(v.window)) out.window = v.window;
  if (typeof v.any === 'string' && v.any) out.any = v.any;
  return out;
}

// Plot ids in the saved order, then the ones it does not name in their own order.
export function orderPlots(ids, saved) {
  const known = saved.filter((id) => ids.includes(id));
  return [...known, ...ids.filter((id) => !known.includes(id))];
}

export function initLayout(app) {
  let live = liveLayout(loadLayout('live'));
  const save = () => saveLayout('live', live);

  // The time window: restored at once, saved on change.
  if (live.window !== null) {
    $('win-select').value = String(live.window);
    app.liveView.setWindow(live.window);
  }
  $('win-select').addEventListener('change', () => { live.window = Number($('win-select').value); save(); });

  function place(plots, box) {
    const ids = plots.map((p) => p.id);
    const order = orderPlots(ids, live.order);
    plots.sort((a, b) => order.indexOf(a.id) - order.indexOf(b.id));
    for (const p of plots) {
      box.append(p.box);
      const hidden = live.hidden.includes(p.id), large = live.large.includes(p.id);
      p.box.hidden = hidden;
      p.box.classList.toggle('large', large);
      p.box.dataset.size = large ? 'large' : 'normal';
      const h = large ? LARGE_HEIGHT : p.baseHeight;
      if (p.height !== h) {
        p.height = h;
        if (p.u) p.u.setSize({ width: p.width(), height: h });
      }
    }
  }

  function menu(plots, box) {
    const list = $('plot-menu-list');
    list.textContent = '';
    for (const p of plots) {
      const id = `plot-show-${p.id}`;
      const cb = el('input', { type: 'checkbox', id, 'data-plot': p.id });
      cb.checked = !live.hidden.includes(p.id);
      cb.addEventListener('change', () => {
        live.hidden = cb.checked ? live.hidden.filter((x) => x !== p.id) : [...live.hidden, p.id];
        save();
        place(plots, box);
      });
      list.append(el('label', { class: 'check', for: id }, cb, ` ${p.titleText()}`));
    }
  }

  // Called by the Live view after it built its plots for a session.
  function applyLive(plots, box) {
    for (const p of plots) {
      if (p.baseHeight === undefined) p.baseHeight = p.height;
      const tools = p.box.querySelector('.plot-tools');
      if (!tools || tools.querySelector('.plot-move-up')) continue;
      const btn = (cls, text, label, fn) => {
        const b = el('button', { type: 'button', class: cls, text, title: label, 'aria-label': `${label}: ${p.titleText()}` });
        b.addEventListener('click', fn);
        return b;
      };
      const move = (d) => () => {
        const ids = plots.map((x) => x.id);
        const i = ids.indexOf(p.id), j = i + d;
        if (j < 0 || j >= ids.length) return;
        [ids[i], ids[j]] = [ids[j], ids[i]];
        live.order = ids;
        save();
        place(plots, box);
        menu(plots, box);
      };
      tools.prepend(
        btn('plot-move-up', '◀', 'Move this plot earlier', move(-1)),
        btn('plot-move-down', '▶', 'Move this plot later', move(1)),
        btn('plot-size', '⤢', 'Large or normal size', () => {
          live.large = live.large.includes(p.id) ? live.large.filter((x) => x !== p.id) : [...live.large, p.id];
          save();
          place(plots, box);
        }),
        btn('plot-hide', '×', 'Hide this plot (Plots menu shows it again)', () => {
          live.hidden = [...live.hidden, p.id];
          save();
          place(plots, box);
          menu(plots, box);
        }),
      );
    }
    // The "Any channel" plot's channel.
    const any = document.getElementById('any-channel');
    if (any) {
      if (live.any && [...any.options].some((o) => o.value === live.any) && any.value !== live.any) {
        any.value = live.any;
        any.dispatchEvent(new Event('change'));
      }
      any.addEventListener('change', () => { live.any = any.value; save(); });
    }
    place(plots, box);
    menu(plots, box);
  }

  $('layout-reset').addEventListener('click', () => {
    clearLayout();
    live = liveLayout(null);
    app.liveView.setWindow(10);
    $('win-select').value = '10';
    if (app.onLayoutReset) app.onLayoutReset();
  });

  return {
    applyLive,
    // The tab: the one saved, if the page has it, when the page is reloaded (or
    // reached by back/forward); a fresh visit opens on Start, where a page
    // without sessions has something to do.
    savedTab: () => {
      const nav = performance.getEntriesByType && performance.getEntriesByType('navigation')[0];
      if (!nav || !['reload', 'back_forward'].includes(nav.type)) return null;
      const t = loadLayout('tab');
      return typeof t === 'string' && document.getElementById(`tab-${t}`) ? t : null;
    },
    saveTab: (name) => saveLayout('tab', name),
  };
}
