"""Driver backends: the simulated plant, and (later) the USB-1208FS over hidapi."""

from .base import Backend, BackendError

__all__ = ["Backend", "BackendError"]
