"""The live MeshCat server listens on 127.0.0.1 only (not 0.0.0.0, not ::)."""

from __future__ import annotations

import pytest

from replearn import run
from replearn.viz import serve

psutil = pytest.importorskip("psutil")


def test_live_server_listens_on_localhost_only():
    view = serve(run("two_link_ch4", trials=1, duration=0.3))
    proc = view.visualizer.window.server_proc
    try:
        server = psutil.Process(proc.pid)
        listening = [c.laddr for c in server.net_connections("inet") if c.status == "LISTEN"]
        port = int(view.url.rsplit(":", 1)[1].split("/")[0])
        assert port in {a.port for a in listening}, (view.url, listening)
        assert len(listening) >= 2  # the web page's port and the ZeroMQ port
        assert {a.ip for a in listening} == {"127.0.0.1"}, listening
    finally:
        view.close()
    assert proc.poll() is not None  # stopped
