"""Warn about unknown command-line arguments of an XML launch file (which cannot call Python):
it includes this file first, with ``declared`` = its argument names, comma separated
(flutter_sim/ros/launch_arguments.py)."""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction

from flutter_sim.ros.launch_arguments import warn_unknown_arguments


def _check(context):
    names = [n for n in context.launch_configurations.get("declared", "").split(",") if n]
    return [warn_unknown_arguments(names)]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("declared", default_value="",
                              description="the including file's argument names, comma separated"),
        OpaqueFunction(function=_check),
    ])
