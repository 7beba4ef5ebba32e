"""A flutter test rehearsal: ``ros2 launch flutter_sim flutter_test.launch.py
[test_card:=PATH] [record_dir:=runs] [estimates_dir:=runs/estimates]``

Brings up the plant (sim_node flying the test card, recording its bag: sample_block,
ground_truth, run_events with each point's start and end) and the reference flutter monitor
(flutter_monitor: sample_block -> /flutter_monitor/estimates, recorded in a bag of its own).
Afterwards grade the run with

    flutter-sim score runs/<run bag> runs/estimates --plot score.png --json-out score.json

sim_node flies the card of its ``test_card`` parameter (flutter_sim/plant/test_card.py) and
exits at the card's end, its bag closed (docs/monitor.md, "sim_node flies a card").
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

from flutter_sim.ros.launch_arguments import warn_unknown_arguments

ARGUMENTS = [
    ("test_card", PathJoinSubstitution([FindPackageShare("flutter_sim"), "config", "test_cards",
                                        "default.yaml"]),
     "test card YAML the plant flies"),
    ("record_dir", "runs", "directory that receives the plant's bag"),
    ("estimates_dir", "runs/estimates", "bag directory of the monitor's estimates"),
    ("air_density", "1.225", "air density for the monitor's flutter margin [kg/m^3]"),
    ("dds_profile", PathJoinSubstitution([FindPackageShare("flutter_sim"), "config",
                                          "fastdds_localhost.xml"]),
     "Fast DDS XML profile of both nodes (default: localhost only)"),
]


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default, description=text)
            for name, default, text in ARGUMENTS]
    plant = Node(
        package="flutter_sim", executable="sim_node", name="sim_node", output="screen",
        parameters=[{
            "test_card": LaunchConfiguration("test_card"),
            "record": True,
            "record_dir": LaunchConfiguration("record_dir"),
            "turbulence_model": "von_karman",
        }],
    )
    monitor = Node(
        package="flutter_sim", executable="flutter_monitor", name="flutter_monitor",
        output="screen",
        parameters=[{
            "record_dir": LaunchConfiguration("estimates_dir"),
            "air_density": ParameterValue(LaunchConfiguration("air_density"), value_type=float),
        }],
    )
    # Fast DDS 2.14 (Jazzy) reads FASTRTPS_DEFAULT_PROFILES_FILE, Fast DDS 3 the FASTDDS_ one
    profile = [SetEnvironmentVariable(var, LaunchConfiguration("dds_profile"))
               for var in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")]
    return LaunchDescription([warn_unknown_arguments([a[0] for a in ARGUMENTS]), *args,
                              *profile, plant, monitor])
