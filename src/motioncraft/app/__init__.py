"""The web app of ``motioncraft serve`` (the ``app`` extra: Gradio): generate and look at motion in a browser.

:mod:`.session` runs requests without any web framework (uploads, generation, files); :mod:`.page` is the
Gradio page around it. Importing this package imports neither Gradio nor torch.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft._lazy import lazy_exports

_LAZY = {
    "LiveSession": "motioncraft.app.live",
    "Request": "motioncraft.app.session",
    "Result": "motioncraft.app.session",
    "Studio": "motioncraft.app.session",
    "build_page": "motioncraft.app.page",
    "launch": "motioncraft.app.page",
}

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.app.live import LiveSession  # noqa: F401
    from motioncraft.app.page import build_page, launch  # noqa: F401
    from motioncraft.app.session import Request, Result, Studio  # noqa: F401


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
