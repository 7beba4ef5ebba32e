"""Two fins side by side, each in its own namespace (fin1, fin2), each with its own bag:
``ros2 launch flutter_sim two_fins.launch.py [airspeed1:=130.0] [airspeed2:=140.0]``.

Unknown arguments are warned about (flutter_sim/ros/launch_arguments.py); dds_profile (default:
the localhost-only config/fastdds_localhost.xml) goes to both fins.

Neither publishes /clock (two clock sources would make /clock jump back and forth); both
stamp in the node clock's time.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.substitutions import FindPackageShare

from flutter_sim.ros.launch_arguments import warn_unknown_arguments

NAMES = ("airspeed1", "airspeed2", "record_dir", "dds_profile")


def generate_launch_description():
    actions = [
        warn_unknown_arguments(NAMES),
        DeclareLaunchArgument("airspeed1", default_value="130.0",
                              description="airspeed of fin1 [m/s]"),
        DeclareLaunchArgument("airspeed2", default_value="140.0",
                              description="airspeed of fin2 [m/s]"),
        DeclareLaunchArgument("record_dir", default_value="runs",
                              description="directory that receives the bags"),
        DeclareLaunchArgument("dds_profile",
                              default_value=PathJoinSubstitution([FindPackageShare("flutter_sim"),
                                                                  "config", "fastdds_localhost.xml"]),
                              description="Fast DDS XML profile of both fins"),
    ]
    one_fin = PathJoinSubstitution([FindPackageShare("flutter_sim"), "launch",
                                    "sim_node.launch.py"])
    for ns, speed in (("fin1", "airspeed1"), ("fin2", "airspeed2")):
        actions.append(IncludeLaunchDescription(
            PythonLaunchDescriptionSource(one_fin),
            launch_arguments={"namespace": ns, "airspeed": LaunchConfiguration(speed),
                              "record_dir": LaunchConfiguration("record_dir"),
                              "dds_profile": LaunchConfiguration("dds_profile"),
                              "publish_clock": "false"}.items()))
    return LaunchDescription(actions)
