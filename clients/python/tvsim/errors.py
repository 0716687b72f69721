"""The one exception type of the client: every REST error body and every
WebSocket ``error`` message becomes a :class:`TvsimError`."""


class TvsimError(Exception):
    """An error reported by the TVSim server, or a failure to reach it.

    Attributes:
        code: the server's error code (``bad_scenario``, ``unknown_field``,
            ``not_found``, ``queue_full``, ...; docs/rest.md and docs/protocol.md
            list them). Failures on the client's side have their own codes:
            ``unreachable`` (no connection could be made), ``connection_lost``
            (a live session's connection dropped and could not be restored, or a
            request that cannot be repeated was in flight when it dropped),
            ``timeout`` (a wait ran out), ``bad_response`` (the server's answer was
            not what the protocol says).
        path: a JSON pointer into the request body or message (``""`` when the
            request as a whole is at fault), e.g. ``/scenario/duration``.
        message: the server's sentence, starting with the path and naming the
            rule and the value.
        status: the HTTP status for REST errors (400, 404, 409, 413, 422, 429,
            503, ...), None for WebSocket errors and client-side failures.
        request: the WebSocket request type that failed (``control``, ...), or
            ``"METHOD /api/v1/..."`` for REST.
        body: the decoded error document as received (or None).
    """

    def __init__(self, code, message, path="", status=None, request=None, body=None):
        super().__init__(message)
        self.code = code
        self.path = path
        self.message = message
        self.status = status
        self.request = request
        self.body = body

    def __str__(self):
        where = " (HTTP %d)" % self.status if self.status else ""
        return "%s%s: %s" % (self.code, where, self.message)

    def __repr__(self):
        return "TvsimError(code=%r, path=%r, message=%r, status=%r)" % (
            self.code, self.path, self.message, self.status)

    @classmethod
    def from_body(cls, doc, status=None, request=None):
        """Builds the exception from a REST error body ``{"error": {...}}`` or a
        WebSocket ``error`` message."""
        e = doc.get("error") if isinstance(doc, dict) and isinstance(doc.get("error"), dict) \
            else doc if isinstance(doc, dict) else {}
        code = e.get("code") or "bad_response"
        message = e.get("message") or ("HTTP %s" % status if status else "error")
        return cls(code, message, path=e.get("path", ""), status=status,
                   request=request or e.get("request"), body=doc)
