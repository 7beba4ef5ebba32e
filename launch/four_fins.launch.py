"""Four fins side by side, each in its own namespace (fin1 .. fin4), each its own sim_node
process with its own bag: ``ros2 launch flutter_sim four_fins.launch.py [airspeed1:=130.0]
... [airspeed4:=145.0] [record_dir:=runs] [record:=true]``.

One process per fin: each plant paces in its own loop thread and costs a fraction of a core
(docs/plant.md: the four-fin figure on a 2-core machine). None publishes /clock (four clock
sources would make /clock jump); all stamp in the node clock's time.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

from flutter_sim.ros.launch_arguments import warn_unknown_arguments

#: (namespace, airspeed argument, default [m/s]): below, near and above the flutter speed
FINS = (("fin1", "airspeed1", "130.0"), ("fin2", "airspeed2", "135.0"),
        ("fin3", "airspeed3", "140.0"), ("fin4", "airspeed4", "145.0"))

ARGUMENTS = [
    ("airspeed1", "130.0", "airspeed of fin1 [m/s]"),
    ("airspeed2", "135.0", "airspeed of fin2 [m/s]"),
    ("airspeed3", "140.0", "airspeed of fin3 [m/s]"),
    ("airspeed4", "145.0", "airspeed of fin4 [m/s]"),
    ("record_dir", "runs", "directory that receives the bags"),
    ("record", "true", "record each fin to its own bag"),
    ("dds_profile", PathJoinSubstitution([FindPackageShare("flutter_sim"), "config",
                                          "fastdds_localhost.xml"]),
     "Fast DDS XML profile of the fins (default: localhost only)"),
]


def generate_launch_description():
    arguments = [DeclareLaunchArgument(name, default_value=default, description=text)
                 for name, default, text in ARGUMENTS]
    one_fin = PathJoinSubstitution([FindPackageShare("flutter_sim"), "launch",
                                    "sim_node.launch.py"])
    fins = [IncludeLaunchDescription(
        PythonLaunchDescriptionSource(one_fin),
        launch_arguments={"namespace": ns, "airspeed": LaunchConfiguration(arg),
                          "record_dir": LaunchConfiguration("record_dir"),
                          "record": LaunchConfiguration("record"),
                          "dds_profile": LaunchConfiguration("dds_profile"),
                          "publish_clock": "false"}.items()) for ns, arg, _ in FINS]
    return LaunchDescription([warn_unknown_arguments([a[0] for a in ARGUMENTS]), *arguments,
                              *fins])
