"""Help a user can act on when the USB-1208FS cannot be reached: where the udev rules are,
which one to install, and the one-line hint the errors carry. No I/O, no ROS.

Two rules ship in ``pt326_driver/udev/`` (install one, not both):

* :data:`RULES_FILE_NAME` (``TAG+="uaccess"``): the user logged in at the machine's seat
  (desktop session) gets access; nothing else to set up.
* :data:`GROUP_RULES_FILE_NAME` (``GROUP="plugdev", MODE="0660"``): every member of the
  ``plugdev`` group gets access, also over ssh or as a system service (no seat).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from pt326_driver.bench.backends.usb1208fs_protocol import DEVICE_ID_TEXT

RULES_FILE_NAME = "70-pt326-usb1208fs.rules"
GROUP_RULES_FILE_NAME = "70-pt326-usb1208fs-plugdev.rules"


def udev_rules_path(name: str = RULES_FILE_NAME) -> str:
    """Where a shipped udev rule is: the source tree, else the installed share directory."""
    source = Path(__file__).resolve().parents[3] / "udev" / name
    if source.is_file():
        return str(source)
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("pt326_driver")) / "udev" / name
        if share.is_file():
            return str(share)
    except Exception:
        pass
    return f"pt326_driver/udev/{name}"


def udev_hint() -> str:
    return ("If the DAQ is plugged in, it may lack the permission rule. Install the rule "
            "shipped in the repository:\n"
            f"  sudo cp {udev_rules_path()} /etc/udev/rules.d/ && sudo udevadm control "
            "--reload-rules && sudo udevadm trigger\n"
            "then unplug and replug the DAQ (list_daq shows the boxes found). Over ssh or as "
            f"a service, install {udev_rules_path(GROUP_RULES_FILE_NAME)} instead and add "
            "the user to the plugdev group.")


def no_device_message(module_names: Sequence[str]) -> str:
    via = " or ".join(module_names) if module_names else "hidapi"
    return (f"no USB-1208FS found ({DEVICE_ID_TEXT}) through {via}. Check the USB cable. "
            + udev_hint())
