// Sessions as the page sees them: the server's description (channels with units,
// inputs), the rolling sample window, the event log entries, the inputs' values
// as last set here, and the plot markers.

import { SampleStore } from './store.js';
import { PALETTE } from './plots.js';
import { tvdSpec } from './inputs.js';

export const WINDOW_SECONDS = 120; // samples kept per session (a rolling window)
const MAX_EVENTS = 500;
const MAX_MARKERS = 200;

let colorIndex = 0;

export class Session {
  constructor(created, meta) {
    this.id = created.session;
    this.token = created.token;
    this.channels = created.channels;
    this.inputs = created.inputs || [];
    this.inputInfo = created.input_info || null;
    this.sampleRate = created.sample_rate || 100;
    this.duration = created.duration;
    this.state = created.state || 'running';
    this.speed = created.speed || 1;
    this.pacing = created.pacing || 'realtime';
    this.label = meta.label;
    this.doc = meta.doc || null;         // the scenario document, when the page has it
    this.mechanism = created.mechanism || meta.mechanism;
    this.vehicle = meta.vehicle;
    this.geometry = meta.geometry;
    this.limits = meta.limits || {};
    this.color = PALETTE[colorIndex++ % PALETTE.length];
    this.epoch = 0;
    this.dropped = 0;
    this.events = [];
    this.markers = [];
    this.values = Object.assign({}, meta.initialInputs || {}); // SI values set from here
    this.touched = new Set();           // inputs the user has set since the start or a reset
    this.request = meta.request || null; // the Start request (a preset's name and overrides)
    this.controls = [];                 // applied controls since the last reset: {t, set} (downloads.js)
    this.sat = {};                      // saturation flags found by the page
    this.subscribed = null;
    this.store = null;
    this.tvd = tvdSpec(this);
    this.tvdOn = meta.tvdOn === undefined ? null : meta.tvdOn;
    if (this.tvd && meta.tvdAmount !== undefined) this.tvd.on = meta.tvdAmount;
    this.closed = false;
    this.phases = meta.phases || [];
    this.phaseIdx = 0;
  }

  // The channels to stream: everything but per-mesh forces and (in vehicle mode)
  // the per-link speeds, which the wheel channels already show.
  streamChannels() {
    const vehicle = this.channels.some((c) => c.name === 'x');
    return this.channels.map((c) => c.name).filter((n) => !/^mesh\./.test(n) && !(vehicle && /^link\./.test(n)));
  }

  startStore(channels) {
    this.subscribed = channels;
    this.store = new SampleStore(channels, Math.ceil(WINDOW_SECONDS * this.sampleRate));
  }

  onFrame(msg) {
    if (!this.store) return;
    if (msg.epoch !== this.epoch) {
      this.epoch = msg.epoch;
      this.store.clear();
      this.markers = [];
      this.sat = {};
    }
    if (msg.dropped) this.dropped += msg.dropped;
    this.store.append(msg.samples);
  }

  unit(name) {
    const c = this.channels.find((ch) => ch.name === name);
    return c ? c.unit : '';
  }

  addEvent(ev) {
    this.events.push(ev);
    if (this.events.length > MAX_EVENTS) this.events.splice(0, this.events.length - MAX_EVENTS);
    if (ev.marker) {
      this.markers.push({ t: ev.t, color: ev.marker });
      if (this.markers.length > MAX_MARKERS) this.markers.splice(0, this.markers.length - MAX_MARKERS);
    }
  }

  now() {
    return this.store ? this.store.last('t') || 0 : 0;
  }
}
