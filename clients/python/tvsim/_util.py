"""Helpers shared by the REST client and the live session."""
import sys
import urllib.parse

try:
    import numpy as _np
except ImportError:  # numpy is optional: traces are then lists
    _np = None

HAVE_NUMPY = _np is not None


def want_numpy(flag):
    """Whether to give arrays: the flag when set, else whether numpy is importable."""
    if flag is None:
        return HAVE_NUMPY
    if flag and not HAVE_NUMPY:
        raise ImportError("numpy=True, but numpy cannot be imported")
    return bool(flag)


def column(values, as_numpy):
    """A list of numbers (null -> None) as a float array (None -> nan) or the list."""
    if as_numpy:
        return _np.asarray([float("nan") if v is None else v for v in values], dtype=float)
    return list(values)


def split_url(url):
    """Normalises a server URL: returns (http_base, ws_url). Accepts http(s)://
    and ws(s):// forms, with or without a trailing /ws or /api/v1."""
    if "://" not in url:
        url = "http://" + url
    u = urllib.parse.urlsplit(url)
    scheme = {"ws": "http", "wss": "https"}.get(u.scheme, u.scheme)
    if scheme not in ("http", "https"):
        raise ValueError("url: must be http://, https://, ws:// or wss://, got %r" % url)
    path = u.path.rstrip("/")
    for tail in ("/ws", "/api/v1"):
        if path.endswith(tail):
            path = path[: -len(tail)]
    base = urllib.parse.urlunsplit((scheme, u.netloc, path, "", ""))
    ws = urllib.parse.urlunsplit(("wss" if scheme == "https" else "ws", u.netloc,
                                  path + "/ws", "", ""))
    return base, ws


def auth_headers(key):
    return {"Authorization": "Bearer " + key} if key else {}


class ProgressBar:
    """A one-line text progress bar on a terminal (stderr by default)."""

    def __init__(self, stream=None, width=30, label="runs"):
        self.stream = stream or sys.stderr
        self.width = width
        self.label = label
        self.shown = False

    @staticmethod
    def wanted(stream=None):
        stream = stream or sys.stderr
        try:
            return stream.isatty()
        except (AttributeError, ValueError):
            return False

    def update(self, done, total, failed=0, state=""):
        frac = done / total if total else 1.0
        n = int(round(frac * self.width))
        line = "\r[%s%s] %d/%d %s %3.0f%%" % ("#" * n, "-" * (self.width - n), done, total,
                                               self.label, 100 * frac)
        if failed:
            line += " (%d failed)" % failed
        if state and state not in ("running", "queued"):
            line += " " + state
        self.stream.write(line)
        self.stream.flush()
        self.shown = True

    def close(self):
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False
