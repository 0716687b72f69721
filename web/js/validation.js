// The Validation view: the server's validation report (`tvsim report`'s page,
// docs/report.md). "Generate" POSTs /api/v1/report, which the server builds on a
// thread of its own (sessions carry on); the view polls GET /api/v1/report for
// progress, then shows the pass/fail summary per section and the page itself in
// a sandboxed iframe (no scripts, nothing loaded: the page is self-contained).
// The server keeps the report for as long as it runs, so opening the tab again
// shows it at once.

import { $, el, getJSON } from './dom.js';

const POLL_MS = 500;

export function initValidation(app) {
  const state = { status: null, polls: 0, error: '', shownHtml: false };
  app.validation = state; // for the browser tests and devtools
  let timer = null;

  function render() {
    const s = state.status;
    const btn = $('val-generate');
    const prog = $('val-progress');
    const msg = $('val-status');
    const running = s && s.state === 'running';
    btn.disabled = !!running || (s && s.state === 'done');
    btn.textContent = s && s.state === 'failed' ? 'Generate again' : 'Generate the report';
    prog.hidden = !running;
    if (running) {
      prog.max = s.total || 22;
      prog.value = s.done || 0;
    }
    let text = state.error;
    if (!text && s) {
      if (s.state === 'idle') text = 'Not generated yet on this server. It runs the seed-paper scenarios (about 20 runs); live sessions carry on meanwhile.';
      else if (running) text = `Generating: ${s.done} of ${s.total || '…'} scenarios run (${(s.elapsed_s || 0).toFixed(0)} s)…`;
      else if (s.state === 'failed') text = `The report could not be generated: ${s.message || 'unknown error'}`;
      else if (s.state === 'done') text = `Generated in ${(s.elapsed_s || 0).toFixed(1)} s.`;
    }
    msg.textContent = text;
    msg.classList.toggle('error', !!state.error || (s && s.state === 'failed'));
    const sum = $('val-summary');
    const list = $('val-cases');
    const frame = $('val-frame');
    if (s && s.state === 'done') {
      sum.hidden = false;
      const total = s.figures_pass + s.figures_fail;
      sum.className = `val-summary ${s.pass ? 'pass' : 'fail'}`;
      sum.textContent = `${s.pass ? '✓ PASS' : '✗ FAIL'}: ${s.figures_pass} of ${total} figures within their criteria, ${s.cases.filter((c) => c.pass).length} of ${s.cases.length} sections pass${s.not_run ? `, ${s.not_run} scenario(s) could not run` : ''}.`;
      list.textContent = '';
      for (const c of s.cases) {
        list.append(el('li', { class: c.pass ? 'pass' : 'fail', 'data-case': c.id },
          el('span', { class: 'mark', text: c.pass ? '✓' : '✗', 'aria-label': c.pass ? 'pass' : 'fail' }), ' ',
          el('span', { text: c.title })));
      }
      if (!state.shownHtml) {
        state.shownHtml = true;
        frame.src = s.html;
        $('val-open').href = s.html;
      }
      frame.hidden = false;
      $('val-open').hidden = false;
    } else {
      sum.hidden = true;
      list.textContent = '';
      frame.hidden = true;
      $('val-open').hidden = true;
    }
  }

  async function poll() {
    timer = null;
    let r;
    try { r = await getJSON('/api/v1/report'); } catch (e) { r = { ok: false, body: null, status: String(e) }; }
    state.polls++;
    if (r.ok) { state.status = r.body; state.error = ''; } else state.error = `The server did not answer the report's status (${r.status}).`;
    render();
    if (r.ok && r.body.state === 'running') schedule();
  }

  function schedule() {
    if (!timer && app.activeTab === 'validation') timer = setTimeout(poll, POLL_MS);
  }

  async function generate() {
    let r;
    try { r = await getJSON('/api/v1/report', { method: 'POST' }); } catch (e) { r = { ok: false, body: null, status: String(e) }; }
    if (r.ok) { state.status = r.body; state.error = ''; } else state.error = (r.body && r.body.error && r.body.error.message) || `HTTP ${r.status}`;
    render();
    if (r.ok && r.body.state === 'running') schedule();
  }

  $('val-generate').addEventListener('click', generate);

  return { shown: () => { if (!timer) poll(); } };
}
