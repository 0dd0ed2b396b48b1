"""The in-browser 3D view of joint positions: an HTML snippet for web pages and notebooks, no network needed.

It takes arrays, not a :class:`~motioncraft.motion.Motion`, so that ``motion/`` (notebooks' rich display) and
``app/`` can both use it without an import cycle; :func:`motioncraft.motion.display.motion_viewer_html` turns a
motion into these arrays.
"""

from motioncraft.viewer.html import MAX_VIEWER_FRAMES, viewer_html, viewer_payload, viewer_script

__all__ = ["MAX_VIEWER_FRAMES", "viewer_html", "viewer_payload", "viewer_script"]
