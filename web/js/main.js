// The TVSim dashboard: boots the views (js/*.js, one module per tab or panel, each
// `initX(app, deps)`), wires them to each other and runs the render loop. Plain ES
// modules, no build step.
//
// `app` is the state the views share: the connection, the server's catalogue, the
// sessions and the one in focus, the live and compare plots and their time windows.
// It is also window.tvsim, for the browser tests and for poking around in devtools.

import { TimeView } from './plots.js';
import { loadCatalogue } from './catalogue.js';
import { initTabs } from './tabs.js';
import { initLayout } from './layout.js';
import { initConnection } from './connection.js';
import { initEventLog } from './event-log.js';
import { initSessionBar } from './session-bar.js';
import { initDrive } from './drive.js';
import { initLive } from './live.js';
import { initCompare } from './compare.js';
import { initBuilder } from './builder.js';
import { initEditor } from './editor.js';
import { initStart } from './start.js';
import { initBatch } from './batch.js';
import { initDownloads } from './downloads.js';
import { initTyres } from './tyres.js';
import { initValidation } from './validation.js';
import { initAuth } from './auth.js';
import { UNIT_SYSTEMS, loadUnitSystem, setUnitSystem, onUnitSystem } from './units.js';

const PLOT_MS = 30; // plots redraw at most this often (data comes at 50 frames/s)

const app = {
  conn: null,
  presets: null,              // GET /api/v1/presets
  scenarios: [],              // GET /api/v1/scenarios
  scenarioDocs: new Map(),    // name -> document (when the server sends them)
  scenarioDocsSupported: null,
  schema: null,               // GET /api/v1/schemas/scenario.json (the editor's checks and completion)
  sessions: new Map(),        // id -> Session (js/sessions.js)
  focus: null,                // the session shown in Live and driven by Drive
  liveView: new TimeView(10),
  cmpView: new TimeView(10),
  livePlots: [],
  cmpPlots: [],
  consoleErrors: [],
  activeTab: 'start',
};
window.tvsim = app;

window.addEventListener('error', (e) => app.consoleErrors.push(String(e.message)));
window.addEventListener('unhandledrejection', (e) => app.consoleErrors.push(String(e.reason && e.reason.message || e.reason)));

// The Units menu: one choice for plots, readouts, sliders and the KPI table.
function initUnits() {
  const sel = document.getElementById('unit-system');
  for (const [k, label] of Object.entries(UNIT_SYSTEMS)) sel.append(Object.assign(document.createElement('option'), { value: k, textContent: label }));
  sel.value = loadUnitSystem();
  sel.addEventListener('change', () => setUnitSystem(sel.value));
}

async function boot() {
  await initAuth(); // before anything talks to the API (js/auth.js)
  initUnits();
  const events = initEventLog(app);
  const layout = initLayout(app);
  app.layout = layout;
  let batch = null;
  const live = initLive(app);
  const compare = initCompare(app);
  const tyres = initTyres(app);
  const validation = initValidation(app);
  const tabs = initTabs(app, {
    onSelect: (name) => {
      layout.saveTab(name);
      if (name === 'live') live.rebuild(true);
      if (name === 'compare') compare.rebuild(true);
      if (name === 'tyres') tyres.shown();
      if (name === 'validation') validation.shown();
      if (name === 'batch' && batch) batch.describeBase();
    },
  });
  const bar = initSessionBar(app, {
    log: events.log,
    onFocus: () => { drive.build(); live.rebuild(true); events.render(); tyres.focusChanged(); if (app.activeTab === 'batch' && batch) batch.describeBase(); },
    onRemoved: () => compare.rebuild(true),
  });
  const drive = initDrive(app, { log: events.log, renderBar: bar.render, closeSession: bar.close });
  initDownloads(app);
  initConnection(app, { log: events.log, checkSaturation: events.checkSaturation, renderBar: () => { bar.render(); drive.syncEnded(); } });
  await loadCatalogue(app);
  const builder = initBuilder(app);
  const editor = initEditor(app);
  const start = initStart(app, { builder, editor, createSession: bar.create, setFocus: bar.setFocus, selectTab: tabs.select });
  batch = initBatch(app, { builderDoc: builder.doc, editorText: editor.text, bundledDoc: start.bundledDoc, bundledName: start.bundledName, viewScenario: start.viewScenario });
  onUnitSystem(() => { drive.build(); live.rebuild(true); compare.rebuild(true); });
  bar.setFocus(null);
  app.onLayoutReset = () => live.rebuild(true);
  // The tab the page showed before the reload (js/layout.js).
  const savedTab = layout.savedTab();
  if (savedTab) tabs.select(savedTab);

  let lastPlotT = 0;
  const frame = (now) => {
    requestAnimationFrame(frame);
    // The page itself stays at the display's rate for the controls; plots at 30 Hz.
    const drawPlots = now - lastPlotT >= PLOT_MS;
    if (drawPlots) lastPlotT = now;
    if (app.activeTab === 'live') live.tick(now, drawPlots);
    else if (app.activeTab === 'compare') compare.tick(now, drawPlots);
    else if (app.activeTab === 'tyres') tyres.tick(now);
  };
  requestAnimationFrame(frame);
  app.ready = true;
  document.body.dataset.ready = '1';
}

boot();
