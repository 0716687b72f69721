"""Python client for the TVSim server (docs/rest.md, docs/protocol.md).

- :class:`Client`: REST: ``validate``, ``run``, ``batch``/``sweep`` with progress,
  ``results``, ``cancel``, ``sensitivity``, ``presets``, ``schema``.
- :class:`Session`: a live simulation over WebSocket (asyncio, python3-websockets):
  frames, ``control``, ``pause``/``resume``/``reset``/``step``, reconnect with the token.
- :class:`TvsimError`: every error the server reports, with ``code``, ``path``,
  ``message`` and ``status``.

Units are SI (s, m, rad, rad/s, N, N*m, W, J) throughout, as the server sends them.
"""
from .client import Batch, Client, RunResult
from .errors import TvsimError

__version__ = "0.1.0"
__all__ = ["Client", "Batch", "RunResult", "Session", "Frame", "TvsimError", "__version__"]


def __getattr__(name):
    # The live session needs websockets; the REST client works without it.
    if name in ("Session", "Frame"):
        from . import session
        return getattr(session, name)
    raise AttributeError("module 'tvsim' has no attribute %r" % name)
