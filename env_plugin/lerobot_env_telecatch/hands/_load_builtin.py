"""Importing this module registers the built-in hands (imported lazily by get_hand)."""
from . import shadow  # noqa: F401

try:  # the parametric LinkerHand-class hands
    from . import linker  # noqa: F401
except ImportError:  # pragma: no cover - only while the module is being written
    pass
