"""Text conditioning: frozen pretrained backends, the trainable text encoder, and a feature cache.

Importing this package is cheap; the MiniLM weights load when a backend is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motioncraft._lazy import lazy_exports

_LAZY = {
    "TEXT_BACKENDS": "motioncraft.text.backends",
    "TextBackend": "motioncraft.text.backends",
    "MiniLMBackend": "motioncraft.text.backends",
    "CLIPTextBackend": "motioncraft.text.backends",
    "build_text_backend": "motioncraft.text.backends",
    "check_captions": "motioncraft.text.backends",
    "TextCondition": "motioncraft.text.encoder",
    "TextEncoder": "motioncraft.text.encoder",
    "TextFeatureCache": "motioncraft.text.cache",
}

__all__ = sorted(_LAZY)

if TYPE_CHECKING:  # pragma: no cover
    from motioncraft.text.backends import (  # noqa: F401
        TEXT_BACKENDS,
        CLIPTextBackend,
        MiniLMBackend,
        TextBackend,
        build_text_backend,
        check_captions,
    )
    from motioncraft.text.cache import TextFeatureCache  # noqa: F401
    from motioncraft.text.encoder import TextCondition, TextEncoder  # noqa: F401


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)
