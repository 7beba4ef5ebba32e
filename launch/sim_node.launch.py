"""One fin: ``ros2 launch flutter_sim sim_node.launch.py [airspeed:=140.0] [namespace:=fin1] ...``

Arguments: namespace, params_file (default: the package's config/sim_node.yaml), airspeed
[m/s], record, record_dir, use_sim_time, publish_clock, dds_profile (default: the package's
config/fastdds_localhost.xml, the localhost-only Fast DDS profile, docs/hardening.md). The
values given here override the params file's. An unknown argument (``airspeeed:=140``) is
warned about, naming the nearest declared one (flutter_sim/ros/launch_arguments.py).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from flutter_sim.ros.launch_arguments import warn_unknown_arguments

ARGUMENTS = [
    ("namespace", "", "namespace of the node and its relative topics (e.g. fin1)"),
    ("params_file", PathJoinSubstitution([FindPackageShare("flutter_sim"), "config",
                                          "sim_node.yaml"]),
     "parameters file (ros__parameters) loaded first"),
    ("airspeed", "130.0", "free-stream airspeed U [m/s]"),
    ("record", "true", "record every topic to a rosbag2/MCAP bag"),
    ("record_dir", "runs", "directory that receives one bag per run"),
    ("use_sim_time", "false", "follow an external /clock in lockstep (co-simulation)"),
    ("publish_clock", "false", "be the clock source: publish sim time on /clock"),
    ("dds_profile", PathJoinSubstitution([FindPackageShare("flutter_sim"), "config",
                                          "fastdds_localhost.xml"]),
     "Fast DDS XML profile of the node (default: localhost only)"),
]


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default, description=text)
            for name, default, text in ARGUMENTS]
    # Fast DDS 2.14 (Jazzy) reads FASTRTPS_DEFAULT_PROFILES_FILE, Fast DDS 3 the FASTDDS_ one
    profile = [SetEnvironmentVariable(var, LaunchConfiguration("dds_profile"))
               for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")]
    node = Node(
        package="flutter_sim",
        executable="sim_node",
        name="sim_node",
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[
            LaunchConfiguration("params_file"),
            {
                "airspeed": ParameterValue(LaunchConfiguration("airspeed"), value_type=float),
                "record": ParameterValue(LaunchConfiguration("record"), value_type=bool),
                "record_dir": LaunchConfiguration("record_dir"),
                "use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"),
                                               value_type=bool),
                "publish_clock": ParameterValue(LaunchConfiguration("publish_clock"),
                                                value_type=bool),
            },
        ],
    )
    return LaunchDescription([warn_unknown_arguments([a[0] for a in ARGUMENTS]), *args,
                              *profile, node])
