"""A live simulation session over the WebSocket protocol ``tvsim.v1``
(docs/protocol.md), for asyncio, with python3-websockets.

::

    async with await tvsim.Session.create(url, preset="toyota_step_steer",
                                          channels=["t", "yaw_rate"], rate=20) as s:
        async for frame in s.frames():
            print(frame.t[-1], frame["yaw_rate"][-1])      # s, rad/s
            await s.control(steer=0.02)                   # rad, road-wheel angle

The session keeps its token: when the connection drops, it reconnects, attaches
with the token, subscribes again with the same settings and goes on; frames
continue without repeating a sample (the server's ring replays what was missed).
"""
import asyncio
import collections
import inspect
import json

import websockets

from ._util import auth_headers, column, split_url, want_numpy
from .errors import TvsimError

PROTOCOL = "tvsim.v1"

# Requests that may be sent again after a reconnect without changing their
# effect: setting the same inputs or state twice is the same as once. `step`
# and `reset` are not (a second step advances again; a second reset starts a
# new epoch), so a drop while one is in flight fails it with connection_lost.
_REPEATABLE = {"control", "pause", "resume", "speed", "share", "subscribe", "unsubscribe",
               "ping", "close"}

_HEADERS_ARG = "additional_headers" if "additional_headers" in \
    inspect.signature(websockets.connect).parameters else "extra_headers"


class Frame:
    """One ``frame`` message: consecutive samples of the subscribed channels.

    Attributes:
        seq: the subscription's frame counter (restarts with a new subscription).
        epoch: bumps on every reset.
        k0: sample index of the first row (its time is k0 / sample_rate, s).
        dt: s between rows (decimate / sample_rate).
        dropped: frames the server skipped for this subscriber before this one.
        channels: the channel names, in column order.
        samples: the rows, a list of lists (a non-finite value is None).

    ``frame["yaw_rate"]`` is one channel's column (a numpy array, or a list when
    numpy is absent or turned off); ``frame.t`` the sample times (s).
    """

    __slots__ = ("session", "seq", "epoch", "k0", "dt", "dropped", "channels", "samples",
                 "sample_rate", "_numpy", "_index")

    def __init__(self, msg, channels, sample_rate, as_numpy):
        self.session = msg.get("session")
        self.seq = msg.get("seq")
        self.epoch = msg.get("epoch", 0)
        self.k0 = msg.get("k0", 0)
        self.dt = msg.get("dt")
        self.dropped = msg.get("dropped", 0)
        self.samples = msg.get("samples") or []
        self.channels = list(channels)
        self.sample_rate = sample_rate
        self._numpy = as_numpy
        self._index = {n: i for i, n in enumerate(self.channels)}

    def __len__(self):
        return len(self.samples)

    def __getitem__(self, name):
        try:
            i = self._index[name]
        except KeyError:
            raise KeyError("no channel %r in this subscription (channels: %s)"
                           % (name, ", ".join(self.channels))) from None
        return column([row[i] for row in self.samples], self._numpy)

    def __contains__(self, name):
        return name in self._index

    @property
    def t(self):
        """The sample times, s (channel ``t`` when subscribed, else from k0 and dt)."""
        if "t" in self._index:
            return self["t"]
        return column([(self.k0 / self.sample_rate) + i * self.dt
                       for i in range(len(self.samples))], self._numpy)

    def columns(self):
        """Every channel's column: name -> samples."""
        return {n: self[n] for n in self.channels}

    def _trim(self, first_row):
        self.samples = self.samples[first_row:]
        self.k0 += first_row * int(round(self.dt * self.sample_rate))

    def __repr__(self):
        return "Frame(seq=%s, epoch=%s, k0=%s, rows=%d)" % (self.seq, self.epoch, self.k0,
                                                              len(self.samples))


class Session:
    """One live session. Make one with :meth:`create` (a new session) or
    :meth:`attach` (an existing one, by id and token); both are coroutines.

    Attributes (after create/attach):
        id: the session id (``s_...``).
        token: the session's token (keep it: it is the only way back in).
        info: the ``created`` (or ``attached``) message: ``channels`` with units,
            ``inputs`` and ``input_info`` (unit, range, initial value of every
            input), ``sample_rate`` (Hz), ``duration`` (s), ``mechanism``, ...
        subscription: the last ``subscribed`` message (``channels``, ``units``,
            ``rate`` frames/s, ``decimate``, ``dt`` s), or None.
        events: every ``event`` message received (``kind``, ``t`` s, ``text``).
        errors: ``error`` messages that answered no request.
        reconnects: how many times the connection was restored.
        state: ``running``, ``paused``, ``finished`` or ``closed`` as last reported.
    """

    def __init__(self, url, key=None, reconnect=True, numpy=None, on_event=None,
                 reconnect_timeout=30.0, request_timeout=30.0, open_timeout=20.0,
                 max_queued_frames=10000, finish_grace=10.0):
        _, self.url = split_url(url)
        self.key = key
        self.reconnect = reconnect
        self.reconnect_timeout = reconnect_timeout
        self.request_timeout = request_timeout
        self.open_timeout = open_timeout
        self.finish_grace = finish_grace
        self.numpy = want_numpy(numpy)
        self.on_event = on_event
        self.id = None
        self.token = None
        self.info = {}
        self.subscription = None
        self.events = []
        self.errors = []
        self.reconnects = 0
        self.state = None
        self.closed_message = None
        self._sub_request = None          # the subscribe settings, sent again on reconnect
        self._ws = None
        self._reader = None
        self._next_id = 1
        self._pending = {}                # id -> [future, message, replies wanted, got]
        self._frames = collections.deque(maxlen=max_queued_frames)
        self._wake = asyncio.Event()
        self._online = asyncio.Event()
        self._lost = None                 # TvsimError once the session cannot be reached
        self._closing = False
        self._finished = False
        self._last = None                 # (epoch, k of the last row delivered)
        self._restoring = {}              # id -> future, replies to attach/subscribe on reconnect
        self._watcher = False             # subscribed read-only, not the owner

    # --- making one ------------------------------------------------------------------

    @classmethod
    async def create(cls, url, scenario=None, *, preset=None, overrides=None, sample_rate=None,
                     pacing=None, speed=None, paused=None, watchable=None, channels=None,
                     rate=None, decimate=None, policy=None, subscribe=True, **options):
        """Creates a session on the server at ``url`` and (by default) subscribes.

        Args:
            scenario: a scenario document, or ``preset`` (a bundled scenario or a
                vehicle preset's name) with ``overrides`` (a JSON merge patch).
            sample_rate: output sample rate, Hz (default: the scenario's).
            pacing: ``"realtime"`` (default; times ``speed``) or ``"max"`` (as fast
                as the subscriber reads).
            speed: real-time factor for realtime pacing (1e-3..1000).
            paused: start paused (then ``resume()`` or ``step()``).
            watchable: let other connections watch read-only.
            channels, rate (frames/s), decimate, policy: the subscription
                (``subscribe=False`` for none; call :meth:`subscribe` later).
            options: those of the constructor: ``key`` (sent as ``Authorization:
                Bearer KEY`` on the handshake), ``reconnect`` (default True),
                ``numpy``, ``on_event`` (a callable for each event),
                ``reconnect_timeout`` (s, default 30), ``request_timeout`` (s to wait
                for a reply, 30), ``open_timeout`` (s, 20), ``max_queued_frames``
                (10000), ``finish_grace`` (s that ``frames()`` waits for the last
                frame after the ``finished`` event, 10).

        Raises TvsimError (``bad_scenario`` with ``path`` ``/scenario/...``, ...).
        """
        s = cls(url, **options)
        msg = {"type": "create"}
        for k, v in (("scenario", scenario), ("preset", preset), ("overrides", overrides),
                     ("sample_rate", sample_rate), ("pacing", pacing), ("speed", speed),
                     ("paused", paused), ("watchable", watchable)):
            if v is not None:
                msg[k] = v
        sub = _sub_fields(channels, rate, decimate, policy) if subscribe else None
        if sub is not None:
            msg["subscribe"] = sub or True
        await s._open()
        try:
            replies = await s._request(msg, replies=2 if sub is not None else 1)
        except BaseException:
            await s._shutdown()
            raise
        # The reader adopted created/subscribed as they came (before any frame or
        # event after them), so the state here is already current.
        if sub is not None:
            s._sub_request = sub
            s.subscription = replies[1]
        return s

    @classmethod
    async def attach(cls, url, session_id, token, *, channels=None, rate=None, decimate=None,
                     policy=None, subscribe=True, **options):
        """Becomes the owner of an existing session (by its id and token) and
        (by default) subscribes; a session paused by its owner's disconnect resumes."""
        s = cls(url, **options)
        s.id = session_id
        s.token = token
        await s._open()
        try:
            await s._request({"type": "attach", "session": session_id, "token": token})
            if subscribe:
                await s.subscribe(channels=channels, rate=rate, decimate=decimate, policy=policy)
        except BaseException:
            await s._shutdown()
            raise
        return s

    @classmethod
    async def watch(cls, url, session_id, token=None, *, channels=None, rate=None,
                    decimate=None, policy=None, **options):
        """Watches a session read-only: subscribes to it without becoming its
        owner. The session must be watchable (``watchable=True`` at create, or
        ``share()``), unless ``token`` is given. Control requests from a watcher
        get ``forbidden``; ``close()`` only closes the watcher's connection. A
        dropped connection is restored by subscribing again."""
        s = cls(url, **options)
        s.id = session_id
        s.token = token
        s._watcher = True
        await s._open()
        try:
            await s.subscribe(channels=channels, rate=rate, decimate=decimate, policy=policy)
        except BaseException:
            await s._shutdown()
            raise
        return s

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        await self.close()

    # --- requests ----------------------------------------------------------------------

    async def subscribe(self, channels=None, rate=None, decimate=None, policy=None):
        """Starts (or changes) the stream of frames: ``channels`` (names, in this
        order; default all), ``rate`` frames/s (default 50), ``decimate`` (every
        Nth sample), ``policy`` (``"drop"`` or ``"disconnect"`` when behind).
        Returns the ``subscribed`` message."""
        sub = _sub_fields(channels, rate, decimate, policy)
        reply = (await self._request(self._with_token(dict(sub, type="subscribe",
                                                           session=self.id))))[0]
        self._sub_request = sub
        self.subscription = reply
        return reply

    async def unsubscribe(self):
        """Stops the stream of frames."""
        reply = (await self._request({"type": "unsubscribe", "session": self.id}))[0]
        self._sub_request = None
        self.subscription = None
        return reply

    async def control(self, inputs=None, **named):
        """Sets inputs (``session.info["input_info"]`` lists them with units and
        ranges), applied at the next tick: ``control(steer=0.02)`` (rad),
        ``control({"throttle": 0.5, "mu": 0.8})``. Returns the ``ack`` (``t``, s:
        when it took effect)."""
        values = dict(inputs or {}, **named)
        if not values:
            raise ValueError("control: give at least one input, e.g. control(steer=0.02)")
        return await self._command({"type": "control", "set": values})

    async def pause(self):
        """Pauses the simulation at the next tick; returns the ``ack``."""
        return await self._command({"type": "pause"})

    async def resume(self):
        """Resumes a paused session; ``bad_state`` after the end (reset first)."""
        return await self._command({"type": "resume"})

    async def reset(self):
        """Back to t = 0 with the scenario's initial state and inputs (controls
        set are cleared); a new epoch of frames starts."""
        self._finished = False
        return await self._command({"type": "reset"})

    async def step(self, dt=None):
        """Advances a paused session by ``dt`` seconds (default: one sample
        period); its samples stream as usual. ``bad_state`` while running.
        Returns the ack once the step is done (after its frames): its ``t`` is
        the time the step reached."""
        msg = {"type": "step"}
        if dt is not None:
            msg["dt"] = dt
        return await self._command(msg)

    async def speed(self, factor=None, pacing=None):
        """Sets the real-time factor and/or the pacing (``"realtime"``/``"max"``)."""
        msg = {"type": "speed"}
        if factor is not None:
            msg["factor"] = factor
        if pacing is not None:
            msg["pacing"] = pacing
        return await self._command(msg)

    async def share(self, watchable=True):
        """Lets other connections watch read-only (or stops letting new ones)."""
        return (await self._request(self._with_token({"type": "share", "session": self.id,
                                                      "watchable": bool(watchable)})))[0]

    async def ping(self):
        """``pong`` with the number of sessions on the server."""
        return (await self._request({"type": "ping"}))[0]

    async def close(self):
        """Frees the session on the server and closes the connection; frames not
        yet read are dropped, and ``frames()`` ends. Safe to call twice; after a
        lost connection it only closes locally."""
        if self._closing:
            return self.closed_message
        try:
            if self._ws is not None and self.closed_message is None and self._lost is None \
                    and self.id and not self._watcher:
                try:
                    reply = (await self._request(self._with_token({"type": "close",
                                                                   "session": self.id})))[0]
                    self.closed_message = reply
                except TvsimError as e:
                    if e.code not in ("not_found", "connection_lost"):
                        raise
        finally:
            await self._shutdown()
        return self.closed_message

    async def frames(self, until_finished=True):
        """Yields :class:`Frame` objects as they arrive, in order, each sample
        once (after a reconnect, rows already delivered are skipped).

        Ends when the session is closed, and, with ``until_finished`` (the
        default), after the frame that holds the last sample before the
        scenario's duration. Raises TvsimError ``connection_lost`` if the
        connection dropped and could not be restored.
        """
        while True:
            while self._frames:
                yield self._frames.popleft()
            if self._lost is not None:
                raise self._lost
            if self.closed_message is not None or self._closing:
                return
            if until_finished and self._finished and self._at_end():
                return
            self._wake.clear()
            if until_finished and self._finished:
                # The finished event can come just before the frame with the last
                # samples; a frame still missing after finish_grace s was dropped.
                try:
                    await asyncio.wait_for(self._wake.wait(), self.finish_grace)
                except asyncio.TimeoutError:
                    return
            else:
                await self._wake.wait()

    # --- internals -----------------------------------------------------------------------

    def _adopt(self, msg):
        self.id = msg.get("session", self.id)
        info = dict(self.info)
        info.update(msg)
        self.info = info
        self.state = msg.get("state", self.state)

    def _with_token(self, msg):
        # Presenting the token lets this client control the session even after
        # another connection attached and became its owner (docs/protocol.md).
        if self.token:
            msg["token"] = self.token
        return msg

    async def _command(self, msg):
        msg = self._with_token(dict(msg, session=self.id))
        return (await self._request(msg))[0]

    async def _open(self):
        self._ws = await self._connect(self.url)
        self._online.set()
        self._reader = asyncio.ensure_future(self._read(self._ws))

    async def _connect(self, url):
        kw = {"subprotocols": [PROTOCOL], "max_size": 64 * 1024 * 1024,
              "open_timeout": self.open_timeout}
        if self.key:
            kw[_HEADERS_ARG] = auth_headers(self.key)
        try:
            return await websockets.connect(url, **kw)
        except (OSError, asyncio.TimeoutError, websockets.InvalidHandshake) as e:
            raise TvsimError("unreachable", "cannot open %s: %s" % (url, e)) from None

    async def _request(self, msg, replies=1):
        """Sends a request with a fresh id; returns the list of its replies (an
        error reply raises TvsimError)."""
        if self._lost is not None:
            raise self._lost
        if self._closing and msg.get("type") != "close":
            raise TvsimError("connection_lost", "the session was closed", request=msg["type"])
        rid = self._next_id
        self._next_id += 1
        msg = dict(msg, id=rid)
        fut = asyncio.get_running_loop().create_future()
        self._pending[rid] = [fut, msg, replies, []]
        try:
            await self._send(msg)
            return await asyncio.wait_for(asyncio.shield(fut), self.request_timeout)
        except asyncio.TimeoutError:
            raise TvsimError("timeout", "no reply to %s within %g s" % (msg["type"],
                                                                        self.request_timeout),
                             request=msg["type"]) from None
        finally:
            self._pending.pop(rid, None)

    async def _send(self, msg):
        await asyncio.wait_for(self._online.wait(), self.reconnect_timeout + self.open_timeout)
        if self._lost is not None:
            raise self._lost
        try:
            await self._ws.send(json.dumps(msg))
        except websockets.ConnectionClosed:
            pass  # the reader reconnects, and sends it again if it can be repeated

    async def _read(self, ws):
        try:
            async for raw in ws:
                self._dispatch(json.loads(raw))
        except websockets.ConnectionClosed:
            pass
        except Exception as e:  # a message not in the protocol: lose the session loudly
            self._fail(TvsimError("bad_response", "bad message from the server: %r" % (e,)))
            return
        if self._closing or self.closed_message is not None:
            return
        if not self.reconnect or not (self.token or self._watcher):
            self._fail(TvsimError("connection_lost", "the connection to %s dropped (close "
                                  "code %s)" % (self.url, ws.close_code)))
            return
        await self._restore()

    def _dispatch(self, msg):
        t = msg.get("type")
        if t == "frame":
            self._on_frame(msg)
            return
        if t == "event":
            self.events.append(msg)
            if msg.get("kind") == "finished":
                self._finished = True
                self.state = "finished"
            if self.on_event:
                self.on_event(msg)
            self._wake.set()
        elif t in ("created", "attached"):
            # Adopted here, before any frame of the session is read after it.
            self._adopt(msg)
            self.token = msg.get("token", self.token)
        elif t == "ack":
            self.state = msg.get("state", self.state)
        elif t == "subscribed" and msg.get("session") == self.id:
            self.subscription = msg
            if not self.info.get("sample_rate") and msg.get("dt"):
                # A watcher has no created message: the rate follows from the subscription.
                self.info["sample_rate"] = (msg.get("decimate") or 1) / msg["dt"]
        elif t == "closed":
            self.closed_message = msg
            self.state = "closed"
            self._wake.set()
        elif t == "error" and "id" not in msg:
            self.errors.append(msg)
        rid = msg.get("id")
        p = self._pending.get(rid) if rid is not None else None
        if p is None:
            return
        fut, req, wanted, got = p
        if fut.done():
            return
        if t == "error":
            fut.set_exception(TvsimError.from_body(msg, request=req["type"]))
            return
        got.append(msg)
        if len(got) >= wanted:
            fut.set_result(got)

    def _on_frame(self, msg):
        if msg.get("session") != self.id:
            return
        sub = self.subscription or {}
        channels = sub.get("channels") or [c.get("name") for c in self.info.get("channels", [])]
        rate = self.info.get("sample_rate") or 1.0
        f = Frame(msg, channels, rate, self.numpy)
        step = int(round(f.dt * rate)) if f.dt else 1
        if self._last is not None:
            epoch, k_last = self._last
            if f.epoch < epoch:
                return
            if f.epoch == epoch:
                # A new subscription replays the ring: skip the rows already given.
                first = max(0, -(-(k_last + 1 - f.k0) // max(step, 1)))
                if first >= len(f.samples):
                    return
                if first:
                    f._trim(first)
            else:
                self._finished = False
        if not f.samples:
            return
        self._last = (f.epoch, f.k0 + step * (len(f.samples) - 1))
        self._frames.append(f)
        self._wake.set()

    def _at_end(self):
        if self._last is None or not self.info.get("duration"):
            return True
        rate = self.info.get("sample_rate") or 1.0
        step = (self.subscription or {}).get("decimate") or 1
        # The next row would lie past the duration: the last one was delivered.
        return (self._last[1] + step) / rate > self.info["duration"] * (1 + 1e-12) + 1e-12

    async def _restore(self):
        """Reconnects and attaches with the token, within reconnect_timeout."""
        self._online.clear()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.reconnect_timeout
        urls = [u for u in (self.info.get("reconnect"), self.url) if u]
        pause = 0.05
        last_error = None
        while not self._closing:
            for url in dict.fromkeys(urls):
                try:
                    ws = await self._connect(url)
                except TvsimError as e:
                    last_error = e
                    continue
                if await self._reattach(ws):
                    return
                last_error = self._lost
                if self._lost is not None:
                    return
            if loop.time() + pause > deadline:
                break
            await asyncio.sleep(pause)
            pause = min(pause * 2, 2.0)
        self._fail(TvsimError("connection_lost", "could not reconnect to session %s within %g s:"
                              " %s" % (self.id, self.reconnect_timeout, last_error)))

    async def _reattach(self, ws):
        """On a new connection: attach, subscribe again, then send the requests
        that were in flight once more (or fail those that cannot be repeated)."""
        self._ws = ws
        self._restoring = {}
        reader = asyncio.ensure_future(self._read_during_attach(ws))
        try:
            for msg in self._restore_messages():
                answer = self._restore_reply(msg["id"])
                await ws.send(json.dumps(msg))
                reply = await asyncio.wait_for(answer, self.request_timeout)
                if reply.get("type") == "error":
                    if reply.get("code") in ("not_found", "forbidden"):
                        self._fail(TvsimError.from_body(reply, request=msg["type"]))
                        await ws.close()
                        return False
                    raise TvsimError.from_body(reply, request=msg["type"])
                if msg["type"] == "attach":
                    self._adopt(reply)
                else:
                    self.subscription = reply
        except (websockets.ConnectionClosed, asyncio.TimeoutError, TvsimError):
            reader.cancel()
            await ws.close()
            return False
        reader.cancel()
        self._restoring = {}
        self.reconnects += 1
        self._reader = asyncio.ensure_future(self._read(ws))
        self._online.set()
        for rid, (fut, req, _, got) in list(self._pending.items()):
            if fut.done():
                continue
            if req["type"] in _REPEATABLE:
                got.clear()
                try:
                    await ws.send(json.dumps(req))
                except websockets.ConnectionClosed:
                    pass
            else:
                fut.set_exception(TvsimError(
                    "connection_lost", "the connection dropped while %s was in flight; it may or "
                    "may not have been applied" % req["type"], request=req["type"]))
        return True

    def _restore_messages(self):
        base = 1 << 40  # ids of their own, apart from the user's requests
        msgs = [] if self._watcher else [{"type": "attach", "id": base + 2 * self.reconnects,
                                          "session": self.id, "token": self.token}]
        if self._sub_request is not None:
            msgs.append(self._with_token(dict(self._sub_request, type="subscribe",
                                              id=base + 2 * self.reconnects + 1,
                                              session=self.id)))
        return msgs

    async def _read_during_attach(self, ws):
        try:
            async for raw in ws:
                msg = json.loads(raw)
                rid = msg.get("id")
                if isinstance(rid, int) and rid >= 1 << 40:
                    fut = self._restoring.get(rid)
                    if fut is not None and not fut.done():
                        fut.set_result(msg)
                else:
                    self._dispatch(msg)
        except websockets.ConnectionClosed:
            pass
        for fut in self._restoring.values():
            if not fut.done():
                fut.set_exception(TvsimError("connection_lost", "dropped again while attaching"))

    def _restore_reply(self, rid):
        fut = asyncio.get_running_loop().create_future()
        self._restoring[rid] = fut
        return fut

    def _fail(self, err):
        self._lost = err
        self.state = "lost"
        self._online.set()
        for fut, _, _, _ in self._pending.values():
            if not fut.done():
                fut.set_exception(err)
        self._wake.set()

    async def _shutdown(self):
        self._closing = True
        self._frames.clear()  # closed by this client: frames not yet read are not wanted
        self._wake.set()
        if self._ws is not None:
            await self._ws.close()
        if self._reader is not None:
            try:
                await asyncio.wait_for(self._reader, 10)
            except (asyncio.TimeoutError, asyncio.CancelledError):
                self._reader.cancel()
        for fut, _, _, _ in self._pending.values():
            if not fut.done():
                fut.set_exception(TvsimError("connection_lost", "the session was closed"))

    def __repr__(self):
        return "Session(%r, state=%r)" % (self.id, self.state)


def _sub_fields(channels, rate, decimate, policy):
    sub = {}
    if channels is not None:
        sub["channels"] = list(channels)
    if rate is not None:
        sub["rate"] = rate
    if decimate is not None:
        sub["decimate"] = decimate
    if policy is not None:
        sub["policy"] = policy
    return sub
