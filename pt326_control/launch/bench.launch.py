"""One PT326 bench: driver, calibration and switching_pi (and record, the console) with one
params file, in one namespace.

    ros2 launch pt326_control bench.launch.py [backend:=usb1208fs] [namespace:=/bench2]
        [params_file:=my_bench.yaml] [record:=true] [console:=true] [use_sim_time:=true]
        [discovery_range:=SUBNET]

* ``params_file`` (default: the installed ``params/pt326.yaml``) goes to every node; its
  ``/**/node`` keys apply in any namespace. ``backend`` decides the bench (the file's
  ``backend`` is overridden), and the file's ``usb1208fs.*`` configure the DAQ.
* ``use_sim_time:=true``: the simulated bench in lock-step; the driver publishes ``/clock`` and
  the other nodes follow it (with several such benches, remap ``/clock``). Not with usb1208fs.
* ``record:=true``: ``record`` writes the bench's topics to ``runs/<UTC time>/bag`` (relative to
  the directory ``ros2 launch`` runs in); ``report`` turns it into the figure and metrics.
* ``console:=true``: the operator console (``pt326_control console``), where installed.
* DDS discovery stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless
  ``discovery_range`` says otherwise (``SUBNET``, ``SYSTEM_DEFAULT``, ``OFF``).

When the driver exits (no DAQ, a bad parameter, Ctrl-C), the whole bench stops with one line
saying why (``OnProcessExit`` -> the ``Shutdown`` event with that reason): a controller
without its driver would run on and say nothing. On a stop the recorder closes last, after
the driver's final 0 V.

Setpoints: ``ros2 topic pub --times 3 /bench2/setpoint std_msgs/msg/Float64 "{data: 45.0}"``
(``--once`` reaches only the first subscriber it matches; ``-w 2 --once`` waits for both the
controller and the recorder).
"""

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from pt326_driver.ros.orderly_stop import driver_exit_line


def _bench_down(event, context):
    """The driver exited: one line saying why, and the whole bench stops. Not when the launch
    is already stopping (Ctrl-C): the driver's exit is then the stop, not its cause."""
    if context.is_shutdown:
        return None
    line = driver_exit_line(event.returncode)
    # the Shutdown event itself: launch's Shutdown action would add a line of its own
    # ("process[driver-1] was required: shutting down launched system")
    return [LogInfo(msg=line), EmitEvent(event=Shutdown(reason=line))]


def generate_launch_description():
    params = LaunchConfiguration("params_file")
    namespace = LaunchConfiguration("namespace")
    sim_time = LaunchConfiguration("use_sim_time")
    # The launch arguments outrank the params file: launch_ros writes a dict of `parameters`
    # to a file of its own, keyed by the node's full name when `name` is given (else /**),
    # and rcl applies the sections in the order their keys first appear: the file's /** and
    # /**/driver, then /bench2/driver. (-p in ros_arguments would come before the files.)
    follow = ["-p", ["use_sim_time:=", sim_time]]  # record, console: no params file
    driver = Node(package="pt326_driver", executable="driver", name="driver",
                  namespace=namespace, output="screen", parameters=[params, {
                      "backend": LaunchConfiguration("backend"), "lockstep": sim_time,
                      "use_sim_time": False}])
    return LaunchDescription([
        DeclareLaunchArgument("backend", default_value="simulated",
                              choices=["simulated", "usb1208fs"],
                              description="the bench: the simulated PT326 or a USB-1208FS"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="the bench's namespace, e.g. /bench2"),
        DeclareLaunchArgument("params_file", default_value=PathJoinSubstitution(
            [FindPackageShare("pt326_control"), "params", "pt326.yaml"]),
            description="ROS params file for every node (usb1208fs.* included)"),
        DeclareLaunchArgument("record", default_value="false", choices=["true", "false"],
                              description="also record the bench to runs/<UTC time>/bag"),
        DeclareLaunchArgument("console", default_value="false", choices=["true", "false"],
                              description="also start the operator console"),
        DeclareLaunchArgument("use_sim_time", default_value="false",
                              choices=["true", "false"],
                              description="lock-step simulation on /clock (simulated only)"),
        DeclareLaunchArgument("discovery_range", default_value="LOCALHOST",
                              choices=["LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF"],
                              description="ROS_AUTOMATIC_DISCOVERY_RANGE of the nodes"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE",
                               LaunchConfiguration("discovery_range")),
        driver,
        RegisterEventHandler(OnProcessExit(target_action=driver, on_exit=_bench_down)),
        Node(package="pt326_driver", executable="calibration", name="calibration",
             namespace=namespace, output="screen",
             parameters=[params, {"use_sim_time": sim_time}]),
        Node(package="pt326_control", executable="switching_pi", name="switching_pi",
             namespace=namespace, output="screen",
             parameters=[params, {"use_sim_time": sim_time}]),
        Node(package="pt326_driver", executable="record", namespace=namespace,
             output="screen", ros_arguments=follow,
             condition=IfCondition(LaunchConfiguration("record"))),
        Node(package="pt326_control", executable="console", namespace=namespace,
             output="screen", ros_arguments=follow,
             condition=IfCondition(LaunchConfiguration("console"))),
    ])
