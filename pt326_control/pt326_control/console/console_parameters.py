"""The console's options as ROS parameters: one schema, plain Python (no rclpy).

``console -p port:=8401`` and ``console --port 8401`` set the same thing; an option given on
the command line wins over ``-p`` and a params file (it is passed to the node as an override,
which rclpy applies after the ``--ros-args`` ones), and the value in force is what
``ros2 param get /console_... port`` says. All are read-only: the web server is bound once,
at start.

The token is not a parameter: every parameter can be read by anyone on the ROS graph
(``ros2 param get``), and the token is what stands between the lab network and the heaters.
It comes from ``--token`` or ``$PT326_CONSOLE_TOKEN``, or is made at start.
"""

from __future__ import annotations

from pt326_sim.parameter_schema import Param, ParameterError, Schema

#: ``namespaces`` holding only this: watch every bench found on the graph.
EVERY_BENCH = "*"

CONSOLE_SCHEMA = Schema((
    Param("host", "127.0.0.1", "Address the web page is served on; a loopback address keeps "
          "it to this machine, any other needs the token for every control", read_only=True),
    Param("port", 8326, "TCP port of the web page (0: any free one)", read_only=True,
          bounds=(0, 65535)),
    Param("namespaces", [EVERY_BENCH], "The benches to watch, by namespace (e.g. /bench2); "
          "[\"*\"]: every bench found on the graph (by its <ns>/temperature topic of "
          "type sensor_msgs/Temperature, or its <ns>/driver node)", read_only=True),
    Param("runs_dir", "runs", "Where recordings go and the last run is found",
          read_only=True),
    Param("lab_dir", "", "The lab directory: one folder per bench, named as its namespace "
          "(lab/bench2 for /bench2), holding its commission runs; the newest identified "
          "commission.json there is set beside the fleet's median (\"\": no fleet checks)",
          read_only=True),
    Param("students_file", "", "A file of NAMESPACE TOKEN lines: each student's token "
          "steers only that bench (the file, not the tokens, is the parameter; \"\": no "
          "students, the instructor's token alone)", read_only=True),
), title="console")


def watched_namespaces(values: dict) -> list[str] | None:
    """The fixed namespaces to watch (normalised to ``/name``), or None: every bench found.
    Raises ParameterError for an empty name or ``*`` beside names."""
    names = [str(n).strip() for n in values["namespaces"]]
    if names == [EVERY_BENCH]:
        return None
    if EVERY_BENCH in names:
        raise ParameterError('namespaces: "*" (every bench) cannot be listed beside names')
    out = []
    for n in names:
        if not n:
            raise ParameterError("namespaces must not hold an empty name (\"/\" is the root "
                                 "namespace)")
        out.append("/" + n.strip("/") if n.strip("/") else "/")
    return out


def build_options(values: dict) -> dict:
    """The whole set, checked: what the console starts with."""
    return {**values, "namespaces": watched_namespaces(values)}
