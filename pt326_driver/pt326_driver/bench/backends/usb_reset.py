"""A USB port reset of the box behind a hidapi path, as MCC's own Linux drivers do on open
(``wjasper/Linux_Drivers``, ``USB/python/usb_1208FS.py``: ``resetDevice()`` after detaching the
kernel driver). Linux only, standard library only. No ROS.

cython-hidapi (0.15) exposes no reset (its API has no ``libusb_reset_device``), and pyusb is
not a dependency of this project, so the reset is the same ioctl libusb's Linux back end uses:
``USBDEVFS_RESET`` on the box's usbfs node ``/dev/bus/usb/BBB/DDD``. That node is found from
the hidapi path through sysfs:

* hidraw paths (``/dev/hidrawN``): ``/sys/class/hidraw/hidrawN/device`` resolves into the USB
  device's directory; its nearest parent with ``busnum`` and ``devnum`` is the device;
* libusb paths (``1-2.3:1.0``, bus-ports:config.interface): ``/sys/bus/usb/devices/1-2.3``.

It needs write access to the usbfs node: both shipped udev rules grant it (their
``SUBSYSTEM=="usb"`` line). The kernel resets the port (the device sees a USB bus reset and is
re-configured; pending transfers to it are cancelled) and returns when that is done.

What a bus reset does to the USB-1208FS's analog output is not documented in any source we
found: the DAC may keep its last value. The driver therefore never counts on it; it writes
0 V as its first command once the box answers again.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Callable
from pathlib import Path

#: ``_IO('U', 20)`` from ``linux/usbdevice_fs.h``.
USBDEVFS_RESET = 0x5514


def usb_device_dir(path: bytes | str, sysfs: str = "/sys") -> Path:
    """The sysfs directory of the USB device behind a hidapi path; OSError if not found."""
    text = path.decode(errors="replace") if isinstance(path, bytes) else str(path)
    root = Path(sysfs)
    if text.startswith("/dev/"):
        start = (root / "class" / "hidraw" / Path(text).name / "device").resolve()
        candidates = [start, *start.parents]
    else:
        candidates = [root / "bus" / "usb" / "devices" / text.split(":", 1)[0]]
    for d in candidates:
        if (d / "busnum").is_file() and (d / "devnum").is_file():
            return d
    raise OSError(f"no USB device found in {sysfs} for {text!r}")


def usb_device_node(path: bytes | str, sysfs: str = "/sys") -> str:
    """``/dev/bus/usb/BBB/DDD`` of the device behind a hidapi path."""
    d = usb_device_dir(path, sysfs)
    bus, dev = (int((d / name).read_text().strip()) for name in ("busnum", "devnum"))
    return f"/dev/bus/usb/{bus:03d}/{dev:03d}"


def reset_usb_device(path: bytes | str, sysfs: str = "/sys",
                     ioctl: Callable[[int, int, int], object] = fcntl.ioctl,
                     open_node: Callable[[str, int], int] = os.open) -> str:
    """Reset the USB port of the device behind ``path``; the usbfs node reset. OSError (no
    such device, no permission, the kernel refused) says why not."""
    node = usb_device_node(path, sysfs)
    fd = open_node(node, os.O_WRONLY)
    try:
        ioctl(fd, USBDEVFS_RESET, 0)
    finally:
        os.close(fd)
    return node


__all__ = ["USBDEVFS_RESET", "reset_usb_device", "usb_device_dir", "usb_device_node"]
