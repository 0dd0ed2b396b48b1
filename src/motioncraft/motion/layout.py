"""The MC-Bench layout, :mod:`motioncraft.layout`, under the name most of the code base imports.

The layout itself lives below ``skeleton/`` (which reads frames) and ``motion/`` (which uses the skeleton), so
that neither package imports the other in a cycle; see ARCHITECTURE.md.
"""

from motioncraft.layout import *  # noqa: F403
from motioncraft.layout import __all__  # noqa: F401
