"""Shared set-up of the Python client's tests: the server harness of
tests/server (its Server class starts the real `tvsim serve` on a free port) and
the client package from clients/python, both put on sys.path."""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "tests", "server"))
sys.path.insert(0, os.path.join(ROOT, "clients", "python"))

import harness  # noqa: E402

# A short car scenario: 0.5 s at 20 Hz is a few ms of work per run.
BASE = {"mode": "vehicle", "vehicle": {"preset": "toyota_new_ev"}, "duration": 0.5,
        "output": {"rate": 20}, "driver": {"initial_speed": 15, "drive_torque": 5}}


def base(**kw):
    doc = dict(BASE)
    doc.update(kw)
    return doc


def http_url(srv):
    return "http://127.0.0.1:%d" % srv.port
