// Saving a plot as SVG or PNG. uPlot draws on a canvas and has no SVG output, so
// the SVG is drawn here from the plot's own data: what the plot shows (its x
// window, its y ranges, the decimated series it drew, the event markers), with
// axes, ticks, axis labels, the title and a legend. The PNG is that SVG
// rasterised at PNG_SCALE times its size, so both files show the same figure.
// plotSVG() is pure (no DOM): tests call it directly.

export const PNG_SCALE = 2;          // PNG pixels per SVG (CSS) pixel: sharp on slides and in print
const TITLE_H = 24, LEGEND_ROW = 18, FONT = 'DejaVu Sans, Arial, Helvetica, sans-serif';

const esc = (s) => String(s).replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;').replace(/"/g, '&quot;');
const r2 = (v) => Math.round(v * 100) / 100;

// About n ticks at 1, 2 or 5 × 10^k over [min, max].
export function niceTicks(min, max, n = 5) {
  if (!(max > min) || !Number.isFinite(min) || !Number.isFinite(max)) return { ticks: [], step: 0 };
  const raw = (max - min) / Math.max(1, n);
  const p = 10 ** Math.floor(Math.log10(raw));
  const f = raw / p;
  const step = (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
  const ticks = [];
  for (let k = Math.ceil(min / step - 1e-9); k * step <= max + step * 1e-9; k++) ticks.push(Math.abs(k * step) < step * 1e-9 ? 0 : k * step);
  return { ticks, step };
}

function tickText(v, step) {
  const d = Math.max(0, Math.min(12, -Math.floor(Math.log10(step) + 1e-9)));
  if (Math.abs(v) >= 1e6 || (Math.abs(v) > 0 && Math.abs(v) < 1e-4)) return v.toExponential(1);
  return v.toFixed(d);
}

// spec: {title, width, height (the plot area with its axes, as on screen),
//   x: {min, max, label}, y: {min, max, label}, y2?: {min, max, label},
//   series: [{label, color, axis: 'y'|'y2', x: [...], y: [...], width, points}],
//   markers?: [{t, color}]}  ->  SVG text.
export function plotSVG(spec) {
  const W = Math.max(200, Math.round(spec.width));
  const series = spec.series || [];
  // The legend: entries laid out in rows (about 7 px per character at 12 px).
  const items = [];
  let lx = 8, rows = series.length ? 1 : 0;
  for (const s of series) {
    const w = 28 + 7 * String(s.label).length;
    if (lx + w > W - 8 && lx > 8) { rows++; lx = 8; }
    items.push({ s, x: lx, row: rows - 1 });
    lx += w + 12;
  }
  const plotH = Math.max(120, Math.round(spec.height));
  const H = TITLE_H + plotH + rows * LEGEND_ROW + 6;
  const left = 64, right = spec.y2 ? 64 : 16, top = TITLE_H + 8, bottom = TITLE_H + plotH - 40;
  const pw = W - left - right, ph = bottom - top;
  const { x } = spec;
  const X = (v) => left + (v - x.min) / (x.max - x.min) * pw;
  const Yof = (a) => (v) => bottom - (v - a.min) / (a.max - a.min) * ph;
  const out = [];
  out.push(`<svg xmlns="http://www.w3.org/2000/svg" width="${W}" height="${H}" viewBox="0 0 ${W} ${H}" font-family="${FONT}" font-size="11">`);
  out.push(`<title>${esc(spec.title)}</title>`);
  out.push(`<rect width="${W}" height="${H}" fill="#ffffff"/>`);
  out.push(`<text x="8" y="17" font-size="13" font-weight="bold" fill="#1c2330">${esc(spec.title)}</text>`);
  out.push(`<defs><clipPath id="plot-area"><rect x="${left}" y="${top}" width="${pw}" height="${ph}"/></clipPath></defs>`);
  // Grid and ticks.
  const g = ['<g class="axes" stroke="#e3e6ea" stroke-width="1" fill="#1c2330">'];
  const xt = niceTicks(x.min, x.max, Math.max(2, Math.round(pw / 90)));
  for (const v of xt.ticks) {
    const px = r2(X(v));
    g.push(`<line x1="${px}" y1="${top}" x2="${px}" y2="${bottom}"/><text x="${px}" y="${bottom + 14}" text-anchor="middle" stroke="none">${tickText(v, xt.step)}</text>`);
  }
  const axisY = (a, side) => {
    if (!a || !(a.max > a.min)) return;
    const Y = Yof(a);
    const yt = niceTicks(a.min, a.max, Math.max(2, Math.round(ph / 40)));
    for (const v of yt.ticks) {
      const py = r2(Y(v));
      if (side === 'left') g.push(`<line x1="${left}" y1="${py}" x2="${left + pw}" y2="${py}"/><text x="${left - 6}" y="${py + 4}" text-anchor="end" stroke="none">${tickText(v, yt.step)}</text>`);
      else g.push(`<text x="${left + pw + 6}" y="${py + 4}" text-anchor="start" stroke="none">${tickText(v, yt.step)}</text>`);
    }
    const lxp = side === 'left' ? 14 : W - 10;
    const cy = r2((top + bottom) / 2);
    g.push(`<text class="axis-label" x="${lxp}" y="${cy}" transform="rotate(-90 ${lxp} ${cy})" text-anchor="middle" font-weight="bold" stroke="none">${esc(a.label || '')}</text>`);
  };
  axisY(spec.y, 'left');
  axisY(spec.y2, 'right');
  g.push(`<text class="axis-label" x="${r2(left + pw / 2)}" y="${bottom + 32}" text-anchor="middle" font-weight="bold" stroke="none">${esc(x.label || '')}</text>`);
  g.push(`<rect x="${left}" y="${top}" width="${pw}" height="${ph}" fill="none" stroke="#9aa3b1"/>`);
  g.push('</g>');
  out.push(g.join(''));
  // Event markers, then the series, clipped to the plot area.
  const body = ['<g clip-path="url(#plot-area)">'];
  for (const m of spec.markers || []) {
    if (!(m.t >= x.min && m.t <= x.max)) continue;
    const px = r2(X(m.t));
    body.push(`<line class="marker" x1="${px}" y1="${top}" x2="${px}" y2="${bottom}" stroke="${esc(m.color)}" stroke-dasharray="4 3"/>`);
  }
  series.forEach((s, i) => {
    const a = s.axis === 'y2' && spec.y2 ? spec.y2 : spec.y;
    if (!a || !(a.max > a.min)) return;
    const Y = Yof(a);
    const xs = s.x || [], ys = s.y || [];
    if (s.width > 0) {
      let d = '', pen = false;
      for (let k = 0; k < xs.length; k++) {
        const v = ys[k];
        if (v === null || v === undefined || !Number.isFinite(v) || !Number.isFinite(xs[k])) { pen = false; continue; }
        d += `${pen ? 'L' : 'M'}${r2(X(xs[k]))} ${r2(Y(v))}`;
        pen = true;
      }
      body.push(`<path class="series" data-series="${i}" data-label="${esc(s.label)}" d="${d}" fill="none" stroke="${esc(s.color)}" stroke-width="${s.width}" stroke-linejoin="round"/>`);
    }
    if (s.points) {
      const dots = [];
      for (let k = 0; k < xs.length; k++) {
        const v = ys[k];
        if (v === null || v === undefined || !Number.isFinite(v)) continue;
        dots.push(`<circle cx="${r2(X(xs[k]))}" cy="${r2(Y(v))}" r="${s.points / 2}"/>`);
      }
      body.push(`<g class="points" data-series="${i}" data-label="${esc(s.label)}" fill="${esc(s.color)}">${dots.join('')}</g>`);
    }
  });
  body.push('</g>');
  out.push(body.join(''));
  // Legend.
  const lg = ['<g class="legend" fill="#1c2330">'];
  for (const it of items) {
    const y = TITLE_H + plotH + it.row * LEGEND_ROW + 12;
    lg.push(`<line x1="${it.x}" y1="${y - 4}" x2="${it.x + 20}" y2="${y - 4}" stroke="${esc(it.s.color)}" stroke-width="3"/><text x="${it.x + 26}" y="${y}">${esc(it.s.label)}</text>`);
  }
  lg.push('</g>');
  out.push(lg.join(''));
  out.push('</svg>');
  return out.join('\n') + '\n';
}

// The spec of what a uPlot instance shows now.
export function specFromUPlot(u, title, markers) {
  const color = (s, i) => {
    const c = typeof s.stroke === 'function' ? s.stroke(u, i) : s.stroke;
    if (typeof c === 'string') return c;
    const p = s.points && (typeof s.points.fill === 'function' ? s.points.fill(u, i) : s.points.fill);
    return typeof p === 'string' ? p : '#1c2330';
  };
  const axisLabel = (scale) => { const a = u.axes.find((x) => (x.scale || 'y') === scale && x !== u.axes[0]); return a ? a.label || '' : ''; };
  const range = (k) => (u.scales[k] && Number.isFinite(u.scales[k].min) && Number.isFinite(u.scales[k].max) ? { min: u.scales[k].min, max: u.scales[k].max, label: axisLabel(k) } : null);
  const series = [];
  u.series.forEach((s, i) => {
    if (i === 0 || s.show === false) return;
    const showPts = s.points && (typeof s.points.show === 'function' ? s.points.show(u, i) : s.points.show);
    series.push({
      label: typeof s.label === 'string' ? s.label : `series ${i}`, color: color(s, i), axis: s.scale === 'y2' ? 'y2' : 'y',
      x: Array.from(u.data[0]), y: Array.from(u.data[i] || []), width: s.width || 0, points: showPts === true ? (s.points.size || 5) : 0,
    });
  });
  const hasY2 = u.series.some((s, i) => i > 0 && s.scale === 'y2' && s.show !== false);
  return {
    title, width: u.width, height: u.height, markers: markers || [],
    x: { min: u.scales.x.min, max: u.scales.x.max, label: u.axes[0] && u.axes[0].label || '' },
    y: range('y'), y2: hasY2 ? range('y2') : null, series,
  };
}

// SVG text -> PNG blob, PNG_SCALE times the SVG's size.
export function svgToPNG(svg, width, height) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => {
      const c = document.createElement('canvas');
      c.width = Math.round(width * PNG_SCALE);
      c.height = Math.round(height * PNG_SCALE);
      const ctx = c.getContext('2d');
      ctx.drawImage(img, 0, 0, c.width, c.height);
      c.toBlob((b) => (b ? resolve(b) : reject(new Error('the browser could not encode the PNG'))), 'image/png');
    };
    img.onerror = () => reject(new Error('the browser could not draw the SVG'));
    img.src = `data:image/svg+xml;charset=utf-8,${encodeURIComponent(svg)}`;
  });
}

export function saveFile(name, type, data) {
  const url = URL.createObjectURL(data instanceof Blob ? data : new Blob([data], { type }));
  const a = document.createElement('a');
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

const fileBase = (s) => String(s || 'plot').replace(/[^\w.-]+/g, '_').replace(/^_+|_+$/g, '').slice(0, 80) || 'plot';

// Two small buttons (PNG, SVG) at the top right of a plot's box. getSVG() returns
// {svg, width, height} of the figure, or null when there is nothing to save yet.
export function addExportButtons(box, { name, title, getSVG }) {
  let tools = box.querySelector(':scope > .plot-tools');
  if (tools) tools.remove();
  tools = document.createElement('span');
  tools.className = 'plot-tools';
  tools.setAttribute('role', 'group');
  for (const kind of ['png', 'svg']) {
    const b = document.createElement('button');
    b.type = 'button';
    b.className = `plot-save plot-save-${kind}`;
    b.textContent = kind.toUpperCase();
    const label = () => (typeof title === 'function' ? title() : title);
    b.title = `Save this plot as ${kind.toUpperCase()}`;
    b.setAttribute('aria-label', `Save the plot "${label()}" as ${kind.toUpperCase()}`);
    b.addEventListener('click', async () => {
      const fig = getSVG();
      if (!fig) return;
      const base = fileBase(typeof name === 'function' ? name() : name);
      if (kind === 'svg') saveFile(`${base}.svg`, 'image/svg+xml', fig.svg);
      else saveFile(`${base}.png`, 'image/png', await svgToPNG(fig.svg, fig.width, fig.height));
    });
    tools.append(b);
  }
  tools.setAttribute('aria-label', 'Save the plot');
  box.prepend(tools);
  return tools;
}

// The figure of a uPlot plot: {svg, width, height}.
export function uplotFigure(u, title, markers) {
  if (!u) return null;
  const svg = plotSVG(specFromUPlot(u, title, markers));
  const m = /width="(\d+)" height="(\d+)"/.exec(svg);
  return { svg, width: Number(m[1]), height: Number(m[2]) };
}

// The figure of an SVG element on the page (the sensitivity bars): the element
// serialised, with a white background, a title and an explicit size.
export function svgElementFigure(svgEl, title) {
  if (!svgEl) return null;
  const vb = (svgEl.getAttribute('viewBox') || '').split(/\s+/).map(Number);
  const width = Math.round(vb[2] || svgEl.clientWidth || 600), height = Math.round(vb[3] || svgEl.clientHeight || 300);
  const c = svgEl.cloneNode(true);
  c.setAttribute('xmlns', 'http://www.w3.org/2000/svg');
  c.setAttribute('width', String(width));
  c.setAttribute('height', String(height + TITLE_H));
  c.setAttribute('viewBox', `0 ${-TITLE_H} ${width} ${height + TITLE_H}`);
  c.setAttribute('font-family', FONT);
  c.setAttribute('font-size', '12');
  const NS = 'http://www.w3.org/2000/svg';
  const bg = document.createElementNS(NS, 'rect');
  bg.setAttribute('x', '0'); bg.setAttribute('y', String(-TITLE_H)); bg.setAttribute('width', String(width)); bg.setAttribute('height', String(height + TITLE_H)); bg.setAttribute('fill', '#ffffff');
  const t = document.createElementNS(NS, 'text');
  t.setAttribute('x', '8'); t.setAttribute('y', String(-7)); t.setAttribute('font-weight', 'bold'); t.setAttribute('font-size', '13');
  t.textContent = title;
  c.prepend(bg, t);
  return { svg: new XMLSerializer().serializeToString(c) + '\n', width, height: height + TITLE_H };
}
