// The Start view: where the scenario comes from (a bundled one, the builder, the
// JSON editor), starting one session or TVD on + TVD off side by side, and the
// server's validation error shown at the field it names.

import { $, el, clearFieldErrors, showFieldError, showFormError, setTextWithDocLinks } from './dom.js';
import { ProtocolError } from './protocol.js';
import { syntaxLine, withTvd, scenarioSummary } from './scenario.js';
import { bundledDoc } from './catalogue.js';

// deps: builder (initBuilder), editor (initEditor), createSession(req, speed),
// setFocus(session), selectTab(name).
export function initStart(app, deps) {
  const { builder, editor } = deps;
  let source = 'bundled', lastSource = 'bundled';

  // Bundled scenarios: vehicle ones first, then the rig ones.
  const sel = $('bundled-select');
  const groups = { vehicle: el('optgroup', { label: 'Vehicle' }), rig: el('optgroup', { label: 'Rig (a driveline on a bench)' }) };
  for (const s of app.scenarios) {
    // A bundled file the server could not read is listed, with its error, but not offered.
    (groups[s.mode] || groups.vehicle).append(el('option', { value: s.name, text: s.error ? `${s.name} (unreadable: ${s.error})` : s.name, disabled: !!s.error }));
  }
  sel.append(groups.vehicle, groups.rig);
  const pick = app.scenarios.find((s) => s.name === 'ntu_vehicle_brake') || app.scenarios.find((s) => !s.error);
  if (pick) sel.value = pick.name;
  if (!app.scenarios.length) {
    sel.disabled = true;
    $('bundled-desc').textContent = 'This server does not list its bundled scenarios (GET /api/v1/scenarios); build one or edit the JSON.';
  }
  const onBundled = () => {
    const s = app.scenarios.find((x) => x.name === sel.value);
    if (s) setTextWithDocLinks($('bundled-desc'), `${s.description || ''} (${scenarioSummary(s)})`);
  };
  sel.addEventListener('change', onBundled);
  onBundled();

  const panels = { bundled: $('src-bundled'), builder: $('src-builder'), json: $('src-json') };
  for (const r of document.querySelectorAll('input[name=source]')) {
    r.addEventListener('change', async () => {
      lastSource = source;
      source = r.value;
      for (const [k, p] of Object.entries(panels)) p.hidden = k !== r.value;
      if (r.value === 'json') await fillJsonFromCurrent();
    });
  }
  $('json-from-builder').addEventListener('click', () => editor.set(JSON.stringify(builder.doc(), null, 2)));
  $('start-form').addEventListener('submit', (e) => { e.preventDefault(); startFromForm(false); });
  $('start-ab').addEventListener('click', () => startFromForm(true));

  const currentSource = () => document.querySelector('input[name=source]:checked').value;

  // An empty editor starts from the scenario the form showed. The bundled document
  // comes over the network: whatever the user typed or pasted meanwhile wins, a
  // late answer never replaces it. #src-json[data-filled] and the
  // "tvsim:editor-filled" event say the editor is settled (tests wait on them).
  let fills = 0;
  async function fillJsonFromCurrent() {
    const panel = $('src-json'), fill = ++fills;
    delete panel.dataset.filled;
    if (!editor.text().trim()) {
      const edits = editor.edits();
      const doc = (lastSource === 'bundled' && await bundledDoc(app, sel.value)) || builder.doc();
      if (fill !== fills) return; // a newer switch to the editor owns the fill
      if (editor.edits() === edits && !editor.text().trim()) editor.set(JSON.stringify(doc, null, 2));
    }
    panel.dataset.filled = '1';
    document.dispatchEvent(new CustomEvent('tvsim:editor-filled'));
  }

  // The document (or preset) the Start form describes. Throws with .jsonLine set
  // for a syntax error in the editor.
  async function scenarioRequest() {
    const src = currentSource();
    if (src === 'bundled') {
      const name = sel.value;
      const doc = await bundledDoc(app, name);
      const meta = app.scenarios.find((s) => s.name === name) || {};
      if (doc) return { kind: 'scenario', doc, label: name };
      return { kind: 'preset', preset: name, label: name, vehicle: meta.vehicle, mechanism: meta.mechanism };
    }
    if (src === 'builder') { const doc = builder.doc(); return { kind: 'scenario', doc, label: doc.name, phases: builder.phases() }; }
    const text = editor.text();
    let doc;
    try { doc = JSON.parse(text); } catch (err) {
      const e = new Error(`invalid JSON: ${err.message}`);
      e.jsonLine = syntaxLine(text, err.message);
      throw e;
    }
    return { kind: 'scenario', doc, label: (doc && doc.name) || 'json' };
  }

  async function startFromForm(ab) {
    clearFieldErrors($('start-form'));
    editor.clearError();
    showFormError($('start-error'), '');
    let req;
    try {
      req = await scenarioRequest();
    } catch (e) {
      if (e.jsonLine !== undefined) editor.showError(e.jsonLine, e.message, '');
      else showFormError($('start-error'), e.message);
      return;
    }
    // The editor's document against the schema first: its problems at their lines,
    // nothing sent while there are any.
    if (currentSource() === 'json' && !editor.checkBeforeSend()) return;
    const dur = $('start-duration').value.trim();
    if (dur) {
      const v = Number(dur);
      if (req.kind === 'scenario') req.doc = { ...req.doc, duration: Number.isFinite(v) ? v : dur };
      else req.overrides = { ...(req.overrides || {}), duration: Number.isFinite(v) ? v : dur };
    }
    const label = $('start-label').value.trim();
    if (label) req.label = label;
    const speed = Number($('start-speed').value);
    const how = $('start-tvd-mode').value;
    const reqs = ab ? [withTvd(req, true, how), withTvd(req, false, how)] : [req];
    $('start-btn').disabled = $('start-ab').disabled = true;
    try {
      let first = null;
      for (const r of reqs) {
        const s = await deps.createSession(r, speed);
        first = first || s;
      }
      if (ab) $('drive-all').checked = true;
      deps.setFocus(first);
      deps.selectTab('live');
    } catch (e) {
      reportScenarioError(e);
    } finally {
      $('start-btn').disabled = $('start-ab').disabled = false;
    }
  }

  // Shows a validation error at the field it names.
  function reportScenarioError(e) {
    const path = (e.path || '').replace(/^\/(scenario|overrides)(?=\/|$)/, '');
    // The server names the field inside the create message (/scenario/road/mu);
    // the user edits the scenario itself (/road/mu).
    const msg = (e.message || String(e)).replace(/^\/(scenario|overrides)(?=\/)/, '').replace(/^\/(scenario|overrides): /, '');
    const src = currentSource();
    if (!(e instanceof ProtocolError) && !e.path) { showFormError($('start-error'), msg); return; }
    if (path === '/duration' && $('start-duration').value.trim()) {
      showFieldError($('start-duration'), msg, path);
      return;
    }
    if (src === 'json') { editor.showPathError(path, msg); return; }
    if (src === 'builder') {
      // The input whose data-path is the longest prefix of the error's path.
      let best = null, bestLen = -1;
      for (const inp of $('src-builder').querySelectorAll('[data-path]')) {
        const p = inp.dataset.path;
        if ((path === p || path.startsWith(`${p}/`)) && p.length > bestLen) { best = inp; bestLen = p.length; }
      }
      if (best) { showFieldError(best, msg, path); best.focus(); return; }
    }
    if (src === 'bundled') {
      const box = $('bundled-error');
      box.textContent = msg;
      box.dataset.path = path;
      box.hidden = false;
      sel.setAttribute('aria-invalid', 'true');
      return;
    }
    showFormError($('start-error'), msg);
  }

  // The scenario in view, for the Batch view's base: the focused session's (as it
  // was started), else the one the Start form shows. {doc, label} or {why}.
  async function viewScenario() {
    const f = app.focus;
    if (f) {
      const req = f.request || {};
      if (f.doc) return { doc: f.doc, label: `${f.label} (the session in Live)` };
      if (req.kind === 'preset') {
        const doc = await bundledDoc(app, req.preset);
        if (doc && !req.overrides) return { doc, label: `${f.label} (the session in Live)` };
      }
      return { why: `the session in Live (${f.label}) was started from a preset the server cannot send as a document; choose another base` };
    }
    try {
      const req = await scenarioRequest();
      if (req.kind === 'scenario') return { doc: req.doc, label: `${req.label} (${currentSource() === 'bundled' ? 'the bundled scenario' : currentSource() === 'builder' ? "the builder's" : "the JSON editor's"} in Start)` };
      return { why: `the server cannot send the bundled scenario "${req.preset}" (GET /api/v1/scenarios/{name}); use the builder or the JSON editor as the base` };
    } catch (e) {
      return { why: e.message };
    }
  }

  // For the Batch view's base scenario.
  return { bundledName: () => sel.value, bundledDoc: () => bundledDoc(app, sel.value), viewScenario };
}
