"""The REST client: one scenario run, batches and sweeps, their results.

Endpoints and bodies are those of docs/rest.md (``/api/v1``). Everything is
synchronous (urllib from the standard library); the live WebSocket sessions are
in :mod:`tvsim.session`. Units are SI throughout (s, m, rad, rad/s, N, N*m, W, J),
as the server sends them; every KPI and channel carries its unit.
"""
import json
import time
import urllib.error
import urllib.parse
import urllib.request

from ._util import ProgressBar, auth_headers, column, split_url, want_numpy
from .errors import TvsimError

FINAL_STATES = ("done", "cancelled")

# Answers that change nothing on the server and say "later": safe to send again,
# even a POST (docs/rest.md, Errors).
RETRYABLE = {(429, "queue_full"), (503, "store_unavailable")}


class RunResult:
    """The result of :meth:`Client.run`.

    Attributes:
        kpis: KPI name -> value (floats in SI units; ``kpi_units`` has the unit).
        kpi_units: KPI name -> unit string (``"s"``, ``"rad/s"``, ``"1"``, ...).
        traces: channel name -> samples (a numpy float array, or a list when numpy
            is absent or was turned off; an empty dict unless traces were asked for).
        units: channel name -> unit string.
        solver: CVODE statistics (``steps``, ``rhs_evals``, ``jac_evals``, ``reinits``).
        raw: the response document as received.
    """

    def __init__(self, doc, as_numpy):
        self.raw = doc
        k = doc.get("kpis") or {}
        self.kpis = {n: (v.get("value") if isinstance(v, dict) else v) for n, v in k.items()}
        self.kpi_units = {n: v.get("unit") for n, v in k.items() if isinstance(v, dict)}
        self.traces = {n: column(v, as_numpy) for n, v in (doc.get("traces") or {}).items()}
        self.units = dict(doc.get("units") or {})
        self.solver = dict(doc.get("solver") or {})

    def __repr__(self):
        return "RunResult(kpis=%d, traces=%s)" % (len(self.kpis), sorted(self.traces))


class Batch:
    """A submitted batch (a list of scenarios or a sweep), as :meth:`Client.batch`
    returns it.

    Attributes:
        id: the batch id (``b_...``).
        status: the latest status document (``state``, ``total``, ``done``,
            ``failed``, ``progress``, ...), refreshed by :meth:`refresh` and
            :meth:`wait`.
    """

    def __init__(self, client, status):
        self.client = client
        self.id = status["id"]
        self.status = status

    @property
    def state(self):
        return self.status.get("state")

    def refresh(self):
        """Fetches the status again and returns it."""
        self.status = self.client.status(self.id)
        return self.status

    def wait(self, progress=None, timeout=None, poll=0.5):
        """Waits until every run has finished or the batch was cancelled; see
        :meth:`Client.wait`. Returns the final status."""
        self.status = self.client.wait(self.id, progress=progress, timeout=timeout, poll=poll)
        return self.status

    def results(self, format="rows", **kw):
        """This batch's results; see :meth:`Client.results`."""
        return self.client.results(self.id, format=format, **kw)

    def cancel(self):
        """Cancels the runs not yet started; see :meth:`Client.cancel`."""
        self.status = self.client.cancel(self.id)
        return self.status

    def sensitivity(self, kpi):
        """First-order sensitivity of a KPI; see :meth:`Client.sensitivity`."""
        return self.client.sensitivity(self.id, kpi)

    def __repr__(self):
        return "Batch(%r, state=%r, done=%s/%s)" % (self.id, self.state, self.status.get("done"),
                                                   self.status.get("total"))


class Client:
    """A client of one TVSim server's REST API.

    Args:
        url: the server, e.g. ``"http://127.0.0.1:8080"`` (a ``ws://`` URL, or one
            ending in ``/ws`` or ``/api/v1``, is accepted too).
        key: an API key; sent as ``Authorization: Bearer KEY`` on every request.
        timeout: seconds to wait for one HTTP answer (``run`` waits for the whole
            simulation, so give long scenarios a long timeout).
        numpy: traces as numpy float arrays (True), lists (False), or arrays when
            numpy can be imported (None, the default).
        retry: seconds during which a request answered 429 ``queue_full`` or 503
            ``store_unavailable`` is sent again (those change nothing on the
            server), with pauses growing from 0.1 s to 5 s; 0 (the default)
            raises at once.
        on_retry: called as ``on_retry(error, attempt)`` before each retry.

    Every error the server answers becomes a :class:`tvsim.TvsimError` with the
    server's ``code``, ``path``, ``message`` and the HTTP ``status``.
    """

    def __init__(self, url="http://127.0.0.1:8080", key=None, timeout=300.0, numpy=None,
                 retry=0.0, on_retry=None):
        self.url, self.ws_url = split_url(url)
        self.key = key
        self.timeout = timeout
        self.numpy = want_numpy(numpy)
        self.retry = retry
        self.on_retry = on_retry

    # --- transport -------------------------------------------------------------

    def request(self, method, path, body=None, query=None, raw=False):
        """One HTTP request to ``/api/v1`` + path. Returns the decoded JSON answer
        (or the bytes with ``raw=True``); raises TvsimError for an error status
        (after retrying a queue_full or store_unavailable for ``retry`` s)."""
        deadline = time.monotonic() + self.retry
        pause = 0.1
        attempt = 0
        while True:
            try:
                return self._request_once(method, path, body, query, raw)
            except TvsimError as e:
                if (e.status, e.code) not in RETRYABLE or time.monotonic() + pause > deadline:
                    raise
                attempt += 1
                if self.on_retry:
                    self.on_retry(e, attempt)
                time.sleep(pause)
                pause = min(pause * 2, 5.0)

    def _request_once(self, method, path, body, query, raw):
        url = self.url + "/api/v1" + path
        if query:
            url += "?" + urllib.parse.urlencode(query)
        data = json.dumps(body).encode() if body is not None else None
        headers = {"Accept": "application/json", **auth_headers(self.key)}
        if data is not None:
            headers["Content-Type"] = "application/json"
        req = urllib.request.Request(url, data=data, method=method, headers=headers)
        what = "%s /api/v1%s" % (method, path)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as r:
                payload = r.read()
                status = r.status
        except urllib.error.HTTPError as e:
            payload = e.read()
            try:
                doc = json.loads(payload)
            except ValueError:
                doc = {"error": {"code": "bad_response", "path": "",
                                 "message": "HTTP %d: %s" % (e.code, payload[:200])}}
            raise TvsimError.from_body(doc, status=e.code, request=what) from None
        except (urllib.error.URLError, OSError) as e:
            reason = getattr(e, "reason", e)
            raise TvsimError("unreachable", "%s: cannot reach %s: %s" % (what, self.url, reason),
                             request=what) from None
        if raw:
            return payload
        try:
            return json.loads(payload) if payload else None
        except ValueError:
            raise TvsimError("bad_response", "%s: HTTP %d with a body that is not JSON"
                             % (what, status), status=status, request=what) from None

    # --- documents ---------------------------------------------------------------

    def health(self):
        """``GET /health``: status, version, sessions, workers, store, uptime_s."""
        return self.request("GET", "/health")

    def presets(self):
        """``GET /presets``: the core's vehicles, tyres and mechanisms, every
        parameter with its default, unit and description."""
        return self.request("GET", "/presets")

    def schema(self):
        """``GET /schemas/scenario.json``: the JSON Schema (2020-12) of scenario documents."""
        return self.request("GET", "/schemas/scenario.json")

    def scenarios(self):
        """``GET /scenarios``: the bundled scenarios (a list of ``{"name", "description",
        "mode", "duration"}``; ``duration`` in s)."""
        return self.request("GET", "/scenarios")["scenarios"]

    def scenario(self, name):
        """``GET /scenarios/{name}``: one bundled scenario document."""
        return self.request("GET", "/scenarios/" + urllib.parse.quote(name, safe=""))

    def validate(self, scenario):
        """``POST /validate``: checks a scenario document. Returns
        ``{"valid": true, "name", "mode", "duration"}``; an invalid one raises
        TvsimError (code ``bad_scenario``, ``path`` inside the scenario, e.g.
        ``/duration``)."""
        return self.request("POST", "/validate", scenario)

    # --- one run -------------------------------------------------------------------

    def run(self, scenario=None, *, preset=None, overrides=None, traces=None, channels=None,
            sample_rate=None, rate=None, numpy=None):
        """``POST /runs``: runs one scenario to its duration and returns a
        :class:`RunResult` (KPIs, and traces when asked for).

        Args:
            scenario: a scenario document (docs/scenario.md), or
            preset: instead, a bundled scenario's or vehicle preset's name, with
            overrides: a JSON merge patch applied to it.
            traces: True for every channel's trace.
            channels: the channels to trace (implies traces), e.g. ``["t", "yaw_rate"]``.
            sample_rate: output sample rate, Hz (default: the scenario's);
                ``rate`` is the same.
            numpy: arrays or lists for this call (default: the client's choice).
        """
        body = _run_options(traces, channels, sample_rate if sample_rate is not None else rate)
        if scenario is not None:
            body["scenario"] = scenario
        if preset is not None:
            body["preset"] = preset
        if overrides is not None:
            body["overrides"] = overrides
        doc = self.request("POST", "/runs", body)
        return RunResult(doc, self.numpy if numpy is None else want_numpy(numpy))

    # --- batches -------------------------------------------------------------------

    def batch(self, scenarios_or_base, sweep=None, *, traces=None, channels=None,
              sample_rate=None, rate=None, name=None, wait=True, progress=None, timeout=None):
        """``POST /batches``: queues a batch and (by default) waits for it.

        Args:
            scenarios_or_base: a list of scenario documents (one run each), or
                the base scenario of a sweep (with ``sweep``).
            sweep: with a base scenario, exactly one of ``{"grid": {pointer: [values]}}``
                (full factorial, the last pointer varies fastest),
                ``{"list": [{pointer: value, ...}, ...]}`` or
                ``{"design": {"type": "lhs"|"sobol"|"random", "samples": N,
                "seed": S, "parameters": [...]}}`` (docs/rest.md, "Designed
                experiments"). Pointers are JSON pointers into the scenario,
                e.g. ``"/controller/kp"``.
            traces, channels, sample_rate (Hz; ``rate`` is the same): as for
                :meth:`run`, for every run.
            name: a label kept with the batch.
            wait: wait until every run has finished (default); False returns at once.
            progress: while waiting: a callable called with the status document
                whenever ``done`` changes (and at the end), or False for no
                progress; None (default) draws a text progress bar when stderr is
                a terminal.
            timeout: seconds to wait at most (None: no limit); TvsimError
                ``timeout`` when it runs out (the batch goes on).

        Returns a :class:`Batch`. A bad batch is refused as a whole: TvsimError
        with the path of the first bad value (``/sweep/grid/~1duration/1``).
        """
        body = _run_options(traces, channels, sample_rate if sample_rate is not None else rate)
        if isinstance(scenarios_or_base, (list, tuple)):
            if sweep is not None:
                raise ValueError("sweep: give a base scenario (a dict), not a list, with a sweep")
            body["scenarios"] = list(scenarios_or_base)
        elif isinstance(scenarios_or_base, dict):
            if not isinstance(sweep, dict):
                raise ValueError("sweep: a base scenario needs sweep={'grid'|'list'|'design': ...}")
            body["sweep"] = dict(sweep, base=scenarios_or_base)
        else:
            raise TypeError("scenarios_or_base: a list of scenarios or a base scenario dict, "
                            "got %s" % type(scenarios_or_base).__name__)
        if name is not None:
            body["name"] = name
        b = Batch(self, self.request("POST", "/batches", body))
        if wait:
            b.wait(progress=progress, timeout=timeout)
        return b

    def sweep(self, base, grid=None, list=None, design=None, **kw):
        """A sweep of ``base``: exactly one of ``grid`` (pointer -> values),
        ``list`` (a list of {pointer: value}) and ``design`` (an lhs, sobol or
        random design). The other arguments are those of :meth:`batch`."""
        given = {k: v for k, v in (("grid", grid), ("list", list), ("design", design))
                 if v is not None}
        if len(given) != 1:
            raise ValueError("sweep: give exactly one of grid, list and design, got %s"
                             % (sorted(given) or "none"))
        return self.batch(base, sweep=given, **kw)

    def status(self, batch_id):
        """``GET /batches/{id}``: state (``queued``, ``running``, ``done``,
        ``cancelling``, ``cancelled``), total, done, failed, progress, errors."""
        return self.request("GET", "/batches/" + _bid(batch_id))

    def wait(self, batch_id, progress=None, timeout=None, poll=0.5):
        """Polls a batch until it is ``done`` or ``cancelled`` and returns its
        status. ``progress`` as for :meth:`batch`; ``poll`` is the longest pause
        between two looks, s (the first looks come sooner)."""
        bar = ProgressBar() if progress is None and ProgressBar.wanted() else None
        callback = progress if callable(progress) else None
        deadline = None if timeout is None else time.monotonic() + timeout
        pause = 0.02
        last = None
        try:
            while True:
                st = self.status(batch_id)
                seen = (st.get("done"), st.get("state"))
                if seen != last:
                    last = seen
                    if callback:
                        callback(st)
                    if bar:
                        bar.update(st.get("done", 0), st.get("total", 0), st.get("failed", 0),
                                   st.get("state", ""))
                if st.get("state") in FINAL_STATES:
                    return st
                if deadline is not None and time.monotonic() > deadline:
                    raise TvsimError("timeout", "batch %s: still %s after %g s (%s/%s runs)"
                                     % (_bid(batch_id), st.get("state"), timeout,
                                        st.get("done"), st.get("total")))
                time.sleep(pause)
                pause = min(pause * 2, poll)
        finally:
            if bar:
                bar.close()

    def results(self, batch_id, format="rows", traces=False, numpy=None):
        """``GET /batches/{id}/results``.

        format:
            ``"rows"`` (default): a list with one flat dict per run, in index
                order: ``index``, ``status``, each varied parameter by its pointer
                (``"/controller/kp"``), each KPI's value by name, ``error`` (None
                unless the run failed) and, when the batch has traces, ``traces``
                (channel -> samples, arrays or lists as for :meth:`run`).
            ``"json"``: the server's document (status fields and ``results``).
            ``"csv"``: the CSV text, one row per run, KPI units in the header;
                ``traces=True`` gives the traces in long form instead.
            ``"mat"``, ``"mat73"``: the MAT-file bytes.
        """
        bid = _bid(batch_id)
        if format in ("rows", "json"):
            doc = self.request("GET", "/batches/%s/results" % bid)
            if format == "json":
                return doc
            as_numpy = self.numpy if numpy is None else want_numpy(numpy)
            return [_row(r, as_numpy) for r in doc.get("results", [])]
        if format in ("csv", "mat", "mat73"):
            q = {"format": format}
            if traces:
                q["traces"] = "true"
            data = self.request("GET", "/batches/%s/results" % bid, query=q, raw=True)
            return data.decode("utf-8") if format == "csv" else data
        raise ValueError("format: must be 'rows', 'json', 'csv', 'mat' or 'mat73', got %r"
                         % (format,))

    def cancel(self, batch_id):
        """``DELETE /batches/{id}``: cancels the runs not yet started (the one in
        progress on each worker finishes). Returns the status (``cancelling`` or
        ``cancelled``); a batch already finished raises TvsimError
        ``already_done`` (status 409)."""
        return self.request("DELETE", "/batches/" + _bid(batch_id))

    def sensitivity(self, batch_id, kpi):
        """``GET /batches/{id}/sensitivity?kpi=NAME``: each varied parameter's
        first-order effect on a KPI (the share of its variance, 0..1, from the
        runs done so far; docs/rest.md names the estimator). Returns the document:
        ``kpi``, ``runs``, ``mean``, ``variance``, ``estimator``, ``reference``,
        ``parameters`` (``path``, ``first_order``, ``classes``)."""
        return self.request("GET", "/batches/%s/sensitivity" % _bid(batch_id), query={"kpi": kpi})

    def __repr__(self):
        return "Client(%r)" % self.url


def _run_options(traces, channels, sample_rate):
    body = {}
    if traces is not None:
        body["traces"] = bool(traces)
    if channels is not None:
        body["channels"] = list(channels)
    if sample_rate is not None:
        body["sample_rate"] = sample_rate
    return body


def _bid(batch_id):
    bid = batch_id.id if isinstance(batch_id, Batch) else str(batch_id)
    # Ids are b_ plus hex; anything else would address another endpoint.
    if not bid or not all(ch.isalnum() or ch in "_-" for ch in bid):
        raise ValueError("batch_id: must be a batch id such as 'b_3f2a...', got %r" % (bid,))
    return bid


def _row(r, as_numpy):
    row = {"index": r.get("index"), "status": r.get("status")}
    row.update(r.get("params") or {})
    for n, v in (r.get("kpis") or {}).items():
        row[n] = v.get("value") if isinstance(v, dict) else v
    row["error"] = r.get("error")
    if "traces" in r:
        row["traces"] = {n: column(v, as_numpy) for n, v in (r.get("traces") or {}).items()}
    return row
