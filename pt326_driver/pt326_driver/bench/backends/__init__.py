"""Driver backends: the simulated plant, and (later) the USB-1208FS over hidapi."""

from pt326_driver.bench.backends.base import Backend, BackendError

__all__ = ["Backend", "BackendError"]
