"""A recorded scene written as one HTML file, or served live on 127.0.0.1."""

from __future__ import annotations

import contextlib
import io
import re
import signal
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from replearn.errors import ReplearnError
from replearn.viz.scene import build_scene


def export_html(history: Any, path: str | Path, **kwargs: Any) -> Path:
    """Write the animation of a History as one self-contained HTML file (no network needed).

    Args:
        history: the run.
        path: the file to write (``.html``).
        **kwargs: options of :func:`build_scene`.

    Returns:
        The path written.
    """
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ReplearnError(f"--html writes an .html file; got '{path}'.")
    vis = build_scene(history, **kwargs)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(vis.static_html(), encoding="utf-8")
    return path


@dataclass
class LiveView:
    """A MeshCat server on 127.0.0.1 that shows an animation.

    Attributes:
        url: the page to open in a browser.
        visualizer: the ``meshcat.Visualizer`` connected to the server.
    """

    url: str
    visualizer: Any

    def close(self) -> None:
        """Stop the server (a subprocess of this one)."""
        proc = getattr(self.visualizer.window, "server_proc", None)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()

    def wait(self) -> None:
        """Block until Ctrl-C (or SIGTERM), then stop the server."""
        wait_all([self])


def wait_all(views: Sequence[LiveView]) -> None:
    """Block until Ctrl-C (or SIGTERM), then stop the servers of ``views``."""
    import time

    def _stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _stop)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        for view in views:
            view.close()


def serve(history: Any, *, wait: bool = False, **kwargs: Any) -> LiveView:
    """Start a MeshCat server on 127.0.0.1 showing the animation of a History.

    Args:
        history: the run.
        wait: block until Ctrl-C (the command line's ``--view``), then stop the server.
        **kwargs: options of :func:`build_scene`.

    Returns:
        The live view (its ``url``; ``close()`` stops the server).
    """
    import meshcat

    recorder = build_scene(history, **kwargs).window
    proc, zmq_url = _start_local_server()
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL; we print ours
            live = meshcat.Visualizer(zmq_url=zmq_url)
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    live.window.server_proc = proc  # LiveView.close() stops it
    recorder.replay(live.window)
    view = LiveView(live.url(), live)
    if not re.match(r"^https?://127\.0\.0\.1:\d+/", view.url):
        view.close()
        raise ReplearnError(f"the MeshCat server did not bind to 127.0.0.1 ({view.url}).")
    if wait:
        print(f"MeshCat: {view.url}  (Ctrl-C to stop)", file=sys.stdout, flush=True)
        view.wait()
    return view


# meshcat 0.3's server binds its ZeroMQ socket to 127.0.0.1 but its web server (tornado's
# Application.listen without an address) to every interface, 0.0.0.0 and ::, and has no
# option to change that: the server is started with listen's address set to 127.0.0.1.
_LOCAL_SERVER = (
    "import tornado.web\n"
    "_listen = tornado.web.Application.listen\n"
    "def _local(self, port, address='127.0.0.1', **kwargs):\n"
    "    return _listen(self, port, address=address, **kwargs)\n"
    "tornado.web.Application.listen = _local\n"
    "from meshcat.servers.zmqserver import main\n"
    "main()\n"
)


def _start_local_server() -> tuple[Any, str]:
    """Start meshcat's server listening on 127.0.0.1 only; (its process, its ZeroMQ url)."""
    import atexit
    import subprocess

    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", _LOCAL_SERVER],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,  # a Ctrl-C in a notebook does not take it down
    )

    def stop() -> None:
        if proc.poll() is None:
            proc.kill()
            proc.wait()

    atexit.register(stop)
    line = ""
    while not line.startswith("zmq_url="):
        raw = proc.stdout.readline() if proc.stdout is not None else b""
        if not raw and proc.poll() is not None:
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            last = err.strip().splitlines()[-1] if err.strip() else f"exit code {proc.returncode}"
            raise ReplearnError(f"the MeshCat server did not start ({last}).")
        line = raw.decode(errors="replace").strip()
    return proc, line.split("=", 1)[1]
