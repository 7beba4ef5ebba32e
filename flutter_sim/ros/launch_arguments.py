"""Unknown launch arguments (``ros2 launch flutter_sim sim_node.launch.py airspeeed:=140``):
``ros2 launch`` silently ignores a ``name:=value`` that no DeclareLaunchArgument declares, so
a misspelt airspeed runs the default one. The launch files call ``warn_unknown_arguments``
first; it warns for each command-line argument that the launched file does not declare,
naming the nearest declared one.

``unknown_argument_warnings`` is the check itself (no ``launch`` import: testable without
it); ``warn_unknown_arguments`` wraps it in a launch ``OpaqueFunction``. Only the first check
of a launch (the top-level file's) reports: it leaves the launch configuration
``FLUTTER_SIM_CHECKED`` behind, which included files see and skip on (their own arguments are
set by the including file, not the command line).

The one call a launch file needs, first in its LaunchDescription::

    from flutter_sim.ros.launch_arguments import warn_unknown_arguments
    LaunchDescription([warn_unknown_arguments(["namespace", "airspeed", ...]), *declared, ...])

(an XML launch file includes launch/check_arguments.launch.py with ``declared`` = its
argument names, comma separated).
"""

from __future__ import annotations

import difflib
import re
from typing import Iterable

__all__ = ["unknown_argument_warnings", "warn_unknown_arguments", "CHECKED"]

CHECKED = "FLUTTER_SIM_CHECKED"
_ARG = re.compile(r"^([A-Za-z_][\w.]*):=(.*)$", re.DOTALL)


def unknown_argument_warnings(argv: Iterable[str], declared: Iterable[str]) -> list[str]:
    """One warning per ``name:=value`` of ``argv`` whose name is not in ``declared``, naming
    the nearest declared name (difflib's ratio >= 0.6) or listing them all."""
    known = sorted({str(d) for d in declared})
    out = []
    for arg in argv:
        m = _ARG.match(str(arg))
        if m is None or m.group(1) in known:
            continue
        name, value = m.group(1), m.group(2)
        near = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
        hint = (f"did you mean {near[0]!r}?" if near else
                f"the declared arguments are: {', '.join(known)}")
        out.append(f"unknown launch argument {name!r} ({name}:={value}) is ignored; {hint}")
    return out


def warn_unknown_arguments(declared: Iterable[str]):
    """A launch action (OpaqueFunction) that logs a warning per unknown command-line argument
    of the top-level launch file (see the module doc)."""
    from launch.actions import OpaqueFunction

    names = tuple(declared)

    def check(context):
        import launch.logging

        if context.launch_configurations.get(CHECKED):
            return []
        context.launch_configurations[CHECKED] = "1"
        logger = launch.logging.get_logger("flutter_sim.launch")
        for text in unknown_argument_warnings(getattr(context, "argv", None) or [], names):
            logger.warning(text)
        return []

    return OpaqueFunction(function=check)
