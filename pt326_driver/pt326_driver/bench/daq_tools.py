"""Bench tools for the USB-1208FS: ``list_daq`` and ``blink_daq``. No ROS.

``list_daq`` lists every USB-1208FS (09db:0082) found, with its serial number and the path
and interface the driver would open, and the hidapi module that found it. It only enumerates:
it never opens a box, so it is safe while the driver runs. Exit status 0 if any box was
found, 1 if none (with the udev hint).

``blink_daq [--serial S]`` blinks the LED of one box so you can tell boxes apart on a bench.
It sends nothing else (the analog output is left alone, so a running driver is not disturbed;
with the libusb module, though, the box is taken from the driver while it blinks). Exit
status 0 on success, 1 if the box cannot be found or reached.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.backends.usb1208fs_device import Usb1208fsDevice
from pt326_driver.bench.backends.usb1208fs_help import no_device_message
from pt326_driver.bench.backends.usb1208fs_hid import (
    HID_MODULE_CHOICES,
    find_boxes,
    resolve_hid_modules,
    select_box,
)
from pt326_driver.bench.backends.usb1208fs_protocol import DEVICE_ID_TEXT


def _module_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--hid-module", choices=HID_MODULE_CHOICES, default="auto",
                        help="hidapi module: hidraw (kernel, shared), hid (libusb), or auto: "
                             "hidraw, else hid (default: %(default)s)")


def list_daq_main(argv: Sequence[str] | None = None, hid_module: Any = None) -> int:
    """``list_daq``: print the USB-1208FS boxes found. ``hid_module``: for tests."""
    parser = argparse.ArgumentParser(
        prog="list_daq",
        description=f"List the Measurement Computing USB-1208FS boxes ({DEVICE_ID_TEXT}) "
                    "attached: serial number, path, interface and hidapi module. Opens "
                    "nothing.")
    parser.add_argument("--all-interfaces", action="store_true",
                        help="list all four HID interfaces of each box, not only interface 0 "
                             "(the one the driver opens)")
    _module_argument(parser)
    args = parser.parse_args(argv)
    try:
        modules = resolve_hid_modules(hid_module, args.hid_module)
        boxes, entries = find_boxes(modules)
    except BackendError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if not entries:
        print(no_device_message([m.name for m in modules]), file=sys.stderr)
        return 1
    module = boxes[0].module.name if boxes else "?"
    rows = ([(e.get("serial_number") or "", e["path"], e.get("interface_number"), module)
             for e in sorted(entries, key=lambda e: (e.get("serial_number") or "",
                                                     e.get("interface_number", -1)))]
            if args.all_interfaces else
            [(b.serial, b.path, b.interface, b.module.name) for b in boxes])
    print(f"{'serial':<10} {'interface':>9}  {'path':<24} module")
    for serial, path, interface, mod in rows:
        text = path.decode(errors="replace") if isinstance(path, bytes) else str(path)
        print(f"{serial or '(none)':<10} {interface!s:>9}  {text:<24} {mod}")
    if not boxes:
        print(f"found {len(entries)} interfaces of {DEVICE_ID_TEXT} but none is interface 0; "
              "replug the DAQ", file=sys.stderr)
        return 1
    print(f"{len(boxes)} USB-1208FS found")
    return 0


def blink_daq_main(argv: Sequence[str] | None = None, hid_module: Any = None) -> int:
    """``blink_daq``: blink the LED of the chosen box. ``hid_module``: for tests."""
    parser = argparse.ArgumentParser(
        prog="blink_daq",
        description="Blink the LED of a USB-1208FS to tell boxes apart on a bench. Nothing "
                    "else is sent (the analog output is not touched).")
    parser.add_argument("--serial", default="",
                        help="serial number of the box (list_daq shows them); may be left out "
                             "when only one box is attached")
    _module_argument(parser)
    args = parser.parse_args(argv)
    try:
        modules = resolve_hid_modules(hid_module, args.hid_module)
        boxes, entries = find_boxes(modules)
        box = select_box(boxes, entries, args.serial, [m.name for m in modules])
        device = Usb1208fsDevice(box)
        device.open()
        try:
            device.blink_led()
        finally:
            device.close()
    except BackendError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"blinked the LED of {box.label} (through {box.module.name})")
    return 0


if __name__ == "__main__":
    raise SystemExit(list_daq_main())
