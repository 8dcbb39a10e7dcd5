"""Every node's /diagnostics status, and the banners they call for. Plain Python; no ROS.

Each status names its node in ``hardware_id`` (the node's full name, namespace included), so
the namespace before the last ``/`` says which bench it belongs to. The driver's status says
whether it is tripped (its ``tripped`` value) and whether its watchdog holds the heater at
0 V (its message); a bench whose samples stop is told from the samples themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pt326_sim.facts import SAMPLE_TIME

LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
#: A status not heard again for this long (s) is shown as stale: its node may be gone.
STALE_AFTER_S = 5.0


def namespace_of(full_name: str) -> str:
    """'/bench2/driver' -> '/bench2'; '/driver' or 'driver' -> '/'."""
    head, _, _ = full_name.rpartition("/")
    return head if head else "/"


#: The node of ``play BAG`` (pt326_driver.bag.play): a namespace it speaks for is a replay.
PLAYER_NODE = "play"

def node_of(full_name: str) -> str:
    return full_name.rpartition("/")[2]


@dataclass
class Status:
    hardware_id: str
    name: str
    level: int
    message: str
    values: dict[str, str]
    received: float  # wall seconds

    def view(self, now: float) -> dict:
        stale = now - self.received > STALE_AFTER_S
        level = 3 if stale else self.level
        return {"node": self.hardware_id, "name": self.name, "level": level,
                "level_name": LEVELS.get(level, str(level)), "message": self.message,
                "age_s": round(now - self.received, 1)}


@dataclass
class HealthBoard:
    """The statuses of one bench's nodes, latest first by key."""

    statuses: dict[tuple[str, str], Status] = field(default_factory=dict)

    def update(self, status: Status) -> None:
        self.statuses[(status.hardware_id, status.name)] = status

    def driver(self) -> Status | None:
        for s in self.statuses.values():
            if node_of(s.hardware_id) == "driver" or s.name.endswith(" driver"):
                return s
        return None

    def player(self) -> Status | None:
        """The status of ``play BAG`` (a replay), if any."""
        for s in self.statuses.values():
            if node_of(s.hardware_id) == PLAYER_NODE:
                return s
        return None

    def controller(self) -> Status | None:
        for s in self.statuses.values():
            if node_of(s.hardware_id) == "switching_pi" or s.name.endswith(" switching_pi"):
                return s
        return None

    def trip(self) -> dict:
        """{'known', 'tripped', 'reason'} from the driver's last status."""
        d = self.driver()
        if d is None:
            return {"known": False, "tripped": False, "reason": "no driver status yet"}
        tripped = d.values.get("tripped", "False") == "True"
        return {"known": True, "tripped": tripped, "reason": d.message if tripped else ""}

    def view(self, now: float) -> list[dict]:
        return [s.view(now) for s in sorted(self.statuses.values(),
                                            key=lambda s: (s.hardware_id, s.name))]


def banners(board: HealthBoard, now: float, last_sample_at: float | None,
            sample_time: float | None, held_off: bool) -> list[dict]:
    """What the operator must see at once: [{'level', 'text'}], most serious first."""
    out = []
    d = board.driver()
    if d is not None and now - d.received <= STALE_AFTER_S:
        if d.values.get("tripped", "False") == "True":
            out.append({"level": 2, "text": f"TRIPPED: {d.message}. Heater off until reset."})
        elif d.level >= 2:
            out.append({"level": 2, "text": f"driver: {d.message}"})
        elif "heater held at 0 V" in d.message:
            out.append({"level": 1, "text": f"watchdog: {d.message}"})
    elif d is not None:
        out.append({"level": 2, "text": f"driver silent for {now - d.received:.0f} s"})
    if held_off and not any("TRIPPED" in b["text"] or "watchdog" in b["text"] for b in out):
        out.append({"level": 1, "text": "the driver holds the heater below the command "
                                        "(applied 0 V while the controller asks for more)"})
    if last_sample_at is not None:
        limit = max(1.0, 10 * (sample_time or SAMPLE_TIME))
        if now - last_sample_at > limit:
            out.append({"level": 2, "text": f"samples stopped: no temperature for "
                                            f"{now - last_sample_at:.0f} s"})
    return out
