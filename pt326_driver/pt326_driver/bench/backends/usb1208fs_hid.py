"""Which hidapi module, and which box: the ``hidapi`` module choice, enumeration, and the
selection of one USB-1208FS. Nothing is opened here (``list_daq`` uses this while the driver
runs). No ROS.

Which hidapi module
    The ``hidapi`` wheel ships two modules with the same API: ``hidraw`` (through the
    kernel's hidraw nodes, so other programs keep access) and ``hid`` (libusb: it detaches
    the kernel driver from the interface it opens). ``hid_module: auto`` tries ``hidraw``
    first and falls back to ``hid`` when ``hidraw`` cannot be imported or lists no box; the
    backend logs which one was used. Another PyPI package also called ``hid`` (ctypes, with
    ``hid.Device``) is not cython-hidapi and is skipped with a note.

Finding the box
    ``enumerate(0x09db, 0x0082)`` lists four interfaces per box, sharing a serial number; the
    one with ``interface_number == 0`` (never list position: the order is often reversed) is
    opened by its path. With several boxes, ``serial_number`` picks one; without it, the
    backend refuses to guess.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from pt326_driver.bench.backends.base import BackendError
from pt326_driver.bench.backends.usb1208fs_help import no_device_message
from pt326_driver.bench.backends.usb1208fs_protocol import (
    COMMAND_INTERFACE,
    DEVICE_ID_TEXT,
    PRODUCT_ID,
    VENDOR_ID,
)

HID_MODULE_CHOICES = ("auto", "hidraw", "hid")
#: What each hidapi module goes through, for the log and ``list_daq``.
HID_MODULE_KINDS = {"hidraw": "Linux hidraw, shared with the kernel",
                    "hid": "libusb, detaches the kernel driver"}


@dataclass(frozen=True)
class HidModule:
    """One hidapi module (``hidraw`` or ``hid``), or an emulation of one."""

    name: str
    module: Any = field(compare=False)

    @property
    def kind(self) -> str:
        return HID_MODULE_KINDS.get(self.name, "injected")

    @classmethod
    def wrap(cls, module: Any) -> HidModule:
        if isinstance(module, HidModule):
            return module
        return cls(str(getattr(module, "__name__", type(module).__name__)), module)


def _is_cython_hidapi(module: Any) -> bool:
    return callable(getattr(module, "enumerate", None)) and callable(getattr(module, "device",
                                                                             None))


def available_hid_modules(preference: str = "auto",
                          import_module: Callable[[str], Any] = importlib.import_module,
                          notes: list[str] | None = None) -> list[HidModule]:
    """The hidapi modules to try, best first: ``hidraw`` then ``hid`` for ``auto``.

    A module that cannot be imported, or a ``hid`` that is not cython-hidapi, is left out
    (with a line in ``notes``). BackendError if none is left.
    """
    if preference not in HID_MODULE_CHOICES:
        raise ValueError(f"hid_module must be one of {', '.join(HID_MODULE_CHOICES)}, "
                         f"got {preference!r}")
    names = ("hidraw", "hid") if preference == "auto" else (preference,)
    notes = notes if notes is not None else []
    found = []
    for name in names:
        try:
            module = import_module(name)
        except ImportError as exc:
            notes.append(f"cannot import {name}: {exc}")
            continue
        if not _is_cython_hidapi(module):
            notes.append(f"module {name!r} is not cython-hidapi (no enumerate()/device()); is "
                         "the other PyPI package 'hid' installed?")
            continue
        found.append(HidModule(name, module))
    if not found:
        raise BackendError(f"hidapi is not usable ({'; '.join(notes)}). Install it in the "
                           "environment the driver runs in: pip install hidapi")
    return found


def resolve_hid_modules(hid_module: Any, preference: str) -> list[HidModule]:
    """Modules to try, in order, from a ``hid_module`` argument: None imports the real ones
    (as ``preference`` says); else one module (or emulation of one) or a list of them."""
    if hid_module is None:
        return available_hid_modules(preference)
    mods = hid_module if isinstance(hid_module, (list, tuple)) else [hid_module]
    wrapped = [HidModule.wrap(m) for m in mods]
    if preference != "auto":
        wrapped = [m for m in wrapped if m.name == preference] or wrapped
    return wrapped


# ---- finding boxes ---------------------------------------------------------------------------
@dataclass(frozen=True)
class BoxInfo:
    """One USB-1208FS as enumerated: its interface-0 entry."""

    serial: str
    path: bytes
    interface: int
    module: HidModule
    interfaces: int  # how many of its interfaces were listed (4 expected)
    product: str = ""

    @property
    def path_text(self) -> str:
        return self.path.decode(errors="replace") if isinstance(self.path, bytes) else str(
            self.path)

    @property
    def label(self) -> str:
        return f"USB-1208FS {self.serial or '(no serial)'} at {self.path_text}"


def _enumerate(module: HidModule) -> list[dict]:
    try:
        entries = module.module.enumerate(VENDOR_ID, PRODUCT_ID)
    except Exception as exc:
        raise BackendError(f"listing USB devices through {module.name} failed: {exc}") from exc
    # hidapi filters by id already; check again in case an injected module does not
    return [e for e in entries
            if e.get("vendor_id") == VENDOR_ID and e.get("product_id") == PRODUCT_ID]


def boxes_from_entries(entries: Sequence[dict], module: HidModule) -> list[BoxInfo]:
    """Group enumerate() entries by serial; one :class:`BoxInfo` per interface-0 entry."""
    per_serial: dict[str, int] = {}
    for e in entries:
        serial = e.get("serial_number") or ""
        per_serial[serial] = per_serial.get(serial, 0) + 1
    boxes = [BoxInfo(serial=e.get("serial_number") or "", path=e["path"],
                     interface=int(e.get("interface_number", -1)), module=module,
                     interfaces=per_serial[e.get("serial_number") or ""],
                     product=e.get("product_string") or "")
             for e in entries if e.get("interface_number") == COMMAND_INTERFACE]
    return sorted(boxes, key=lambda b: (b.serial, b.path))


def find_boxes(modules: Sequence[Any]) -> tuple[list[BoxInfo], list[dict]]:
    """Enumerate through the first module (in order) that lists any USB-1208FS interface.

    Returns the boxes (interface 0 of each) and all raw entries of that module.
    """
    for module in map(HidModule.wrap, modules):
        entries = _enumerate(module)
        if entries:
            return boxes_from_entries(entries, module), entries
    return [], []


def select_box(boxes: Sequence[BoxInfo], entries: Sequence[dict], serial: str,
               module_names: Sequence[str]) -> BoxInfo:
    """The box to open: the one with ``serial``, or the only one. BackendError otherwise."""
    if not boxes:
        if entries:
            raise BackendError(f"found USB-1208FS interfaces ({DEVICE_ID_TEXT}) but none with "
                               f"interface number {COMMAND_INTERFACE}: "
                               f"{sorted({e.get('interface_number') for e in entries})}. "
                               "Replug the DAQ; if that persists, it is not a USB-1208FS.")
        raise BackendError(no_device_message(module_names))
    serials = ", ".join(b.serial or "(none)" for b in boxes)
    if serial:
        chosen = [b for b in boxes if b.serial == serial]
        if not chosen:
            raise BackendError(f"no USB-1208FS with serial number {serial!r}; found: {serials}. "
                               "Set usb1208fs.serial_number to one of them (list_daq shows "
                               "them; blink_daq --serial S tells the boxes apart).")
    else:
        chosen = list(boxes)
        if len(chosen) > 1:
            raise BackendError(f"{len(chosen)} USB-1208FS boxes found (serial numbers "
                               f"{serials}); set usb1208fs.serial_number to the one wired to "
                               "the trainer (blink_daq --serial S tells them apart).")
    if len(chosen) > 1:
        raise BackendError(f"{len(chosen)} USB-1208FS boxes share serial number "
                           f"{chosen[0].serial!r}; unplug all but one.")
    return chosen[0]



__all__ = ["HID_MODULE_CHOICES", "HID_MODULE_KINDS", "BoxInfo", "HidModule",
           "available_hid_modules", "boxes_from_entries", "find_boxes", "resolve_hid_modules",
           "select_box"]
