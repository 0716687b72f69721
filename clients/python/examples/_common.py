"""Shared by the examples: the server URL argument, and the client package from
this source tree when it is not installed."""
import argparse
import os
import sys

try:
    import tvsim  # noqa: F401
except ImportError:  # run from the source tree without installing
    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def parser(doc):
    p = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    p.add_argument("--url", default="http://127.0.0.1:8080",
                   help="the tvsim server (default %(default)s)")
    p.add_argument("--key", default=os.environ.get("TVSIM_API_KEY"),
                   help="API key (default: $TVSIM_API_KEY)")
    p.add_argument("--quick", action="store_true", help="a smaller study (for the test suite)")
    return p


def table(rows, columns, formats):
    """Prints rows (dicts) as a fixed-width text table."""
    heads = [c[1] for c in columns]
    cells = [[fmt % r[key] if r.get(key) is not None else "-" for (key, _), fmt
              in zip(columns, formats)] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(heads)]
    print("  ".join(h.rjust(w) for h, w in zip(heads, widths)))
    for c in cells:
        print("  ".join(x.rjust(w) for x, w in zip(c, widths)))
