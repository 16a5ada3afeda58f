"""MeshCat commands recorded instead of sent, and the page that replays them with no server."""

from __future__ import annotations

import base64
import html as html_lib
from pathlib import Path
from typing import Any


class _Lowered:
    """A command already lowered to its message (what ``ViewerWindow.send`` wants)."""

    def __init__(self, message: dict[str, Any]) -> None:
        self.message = message

    def lower(self) -> dict[str, Any]:
        return self.message


class SceneRecorder:
    """A MeshCat window that keeps the commands it is sent, for a file or a later server.

    ``meshcat.Visualizer(window=SceneRecorder())`` draws into it as into a live viewer;
    ``visualizer.static_html()`` then gives the HTML page (MeshCat's static export, made here
    without a server).
    """

    def __init__(self, title: str = "replearn") -> None:
        self.messages: list[dict[str, Any]] = []
        self.title = title
        self.caption = ""

    def send(self, command: Any) -> None:
        """Keep one command (set_object, set_transform, set_property, set_animation, ...)."""
        self.messages.append(command.lower())

    def replay(self, window: Any) -> None:
        """Send every kept command to another window (a live MeshCat server's)."""
        for message in self.messages:
            window.send(_Lowered(message))

    def get_scene(self) -> str:
        """The self-contained HTML page: the MeshCat viewer inlined, then every command.

        Unlike meshcat's own export, the commands are applied one after the other (each
        ``fetch`` of a ``data:`` URL awaited), so that a large mesh cannot arrive after the
        commands that colour it; when all are applied, ``window.replearnReady`` is true.
        """
        import umsgpack

        viewer_js = (_meshcat_dist() / "main.min.js").read_text()
        blobs = ",\n".join(
            '"' + base64.b64encode(umsgpack.packb(m)).decode("ascii") + '"' for m in self.messages
        )
        title = html_lib.escape(self.title)
        caption = html_lib.escape(self.caption)
        return _PAGE.format(
            title=title, caption=caption, viewer_js=viewer_js.replace("</script", "<\\/script"),
            commands=blobs,
        )  # fmt: skip


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#replearn-caption {{ position: absolute; left: 8px; top: 8px; padding: 4px 8px;
  font: 13px sans-serif; color: #111; background: rgba(255, 255, 255, 0.75);
  border-radius: 4px; pointer-events: none; white-space: pre; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="replearn-caption">{caption}</div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var replearnCommands = [
{commands}
];
window.replearnReady = false;
(async function () {{
  for (const blob of replearnCommands) {{
    const response = await fetch("data:application/octet-binary;base64," + blob);
    viewer.handle_command_bytearray(new Uint8Array(await response.arrayBuffer()));
  }}
  viewer.set_dirty();
  window.replearnReady = true;
}})();
</script>
</body>
</html>
"""


def _meshcat_dist() -> Path:
    import meshcat

    return Path(meshcat.__file__).resolve().parent / "viewer" / "dist"
