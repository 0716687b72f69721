// What the server offers: its presets (GET /api/v1/presets: vehicles, tires,
// mechanisms, controllers, manoeuvres), its bundled scenarios
// (GET /api/v1/scenarios, each document from /api/v1/scenarios/{name}) and the
// scenario schema (GET /api/v1/schemas/scenario.json).

import { getJSON } from './dom.js';

export async function loadCatalogue(app) {
  try {
    const r = await getJSON('/api/v1/presets');
    app.presets = r.ok ? r.body : null;
  } catch { app.presets = null; }
  let list = null;
  try {
    const r = await getJSON('/api/v1/scenarios');
    if (r.ok && r.body) list = Array.isArray(r.body) ? r.body : Array.isArray(r.body.scenarios) ? r.body.scenarios : null;
    if (list) app.scenarioDocsSupported = true;
  } catch { /* fallback below */ }
  if (!list) {
    // An older server without GET /api/v1/scenarios: no bundled list (the builder
    // and the editor still work).
    list = [];
    app.scenarioDocsSupported = false;
  }
  app.scenarios = list;
  // The scenario schema, for the editor's checks and completion (null: the editor
  // leaves validation to the server).
  try {
    const r = await getJSON('/api/v1/schemas/scenario.json');
    app.schema = r.ok && r.body && typeof r.body === 'object' ? r.body : null;
  } catch { app.schema = null; }
}

// A bundled scenario's document, fetched once; null when the server cannot send it.
export async function bundledDoc(app, name) {
  if (app.scenarioDocs.has(name)) return app.scenarioDocs.get(name);
  if (app.scenarioDocsSupported === false) return null;
  try {
    const r = await getJSON(`/api/v1/scenarios/${encodeURIComponent(name)}`);
    if (r.ok && r.body && typeof r.body === 'object') {
      app.scenarioDocsSupported = true;
      app.scenarioDocs.set(name, r.body);
      return r.body;
    }
    if (r.status === 404 && !app.scenarioDocsSupported) app.scenarioDocsSupported = false;
  } catch { /* fall through */ }
  return null;
}
