"""The node's command line, checked before rclpy sees it, so that a bad argument is a message
naming it (and exit code 2), not a traceback from rcl.

``sim_node [--ros-args ARGS... [--]]``: sim_node takes no arguments of its own. Inside
``--ros-args`` the ROS 2 arguments are checked:
  -p/--param NAME:=VALUE       VALUE must be YAML; an unknown NAME is warned about, with the
                               nearest known name (``airspeeed`` -> ``airspeed``)
  --params-file FILE           FILE must exist, be UTF-8 YAML without duplicate keys, and have
                               the rcl layout ``<node or /**>: {ros__parameters: {...}}``;
                               unknown parameter names of this node are warned about
  -r/--remap FROM:=TO          __ns:= must be a valid namespace, __node:= a valid node name
  -e/--enclave, --log-level, --log-file-name, --log-config-file  (take a value)
  --enable-/--disable-rosout-logs, -stdout-logs, -external-lib-logs
Values of known parameters are checked by the node itself (parameters.validate), which
refuses a bad one at start with the parameter named.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path

from flutter_sim.ros.parameters import PARAMETERS
from flutter_sim.config.yaml_file import YamlFileError, load_yaml_file, load_yaml_text

__all__ = ["ArgumentError", "CheckedArguments", "check_arguments", "nearest_name",
           "known_parameter_names", "NODE_NAME"]

NODE_NAME = "sim_node"
#: parameters every rclpy node declares beside ours
_RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
_WITH_VALUE = {"-p", "--param", "-r", "--remap", "--params-file", "-e", "--enclave",
               "--log-level", "--log-file-name", "--log-config-file"}
_FLAGS = {f"--{a}-{b}-logs" for a in ("enable", "disable") for b in ("rosout", "stdout", "external-lib")}


class ArgumentError(ValueError):
    """A bad command-line argument; the message names it and its value."""


@dataclass
class CheckedArguments:
    warnings: list[str] = field(default_factory=list)
    namespace: str = "/"
    node_name: str = NODE_NAME


def known_parameter_names() -> list[str]:
    return [*PARAMETERS, *_RCLPY_PARAMETERS]


def nearest_name(name: str, known: list[str] | None = None) -> str | None:
    """The known parameter name closest to ``name`` (None when nothing is close)."""
    match = difflib.get_close_matches(name, known or known_parameter_names(), n=1, cutoff=0.6)
    return match[0] if match else None


def _unknown(name: str, where: str) -> str:
    near = nearest_name(name)
    hint = f"; did you mean {near!r}?" if near else f" (known: {', '.join(known_parameter_names())})"
    return f"{where}: unknown parameter {name!r} is ignored{hint}"


def check_arguments(argv: list[str]) -> CheckedArguments:
    """Check ``argv`` (without the program name); ArgumentError on the first bad one, else the
    warnings to log (unknown parameter names) and the node's namespace and name."""
    out = CheckedArguments()
    params_files: list[tuple[str, Path]] = []
    overrides: list[str] = []
    i, in_ros = 0, False
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--" and in_ros:
            in_ros = False
        elif not in_ros:
            raise ArgumentError(f"unknown argument {arg!r}: sim_node takes none of its own; "
                                f"give ROS arguments after --ros-args (e.g. --ros-args -p "
                                f"airspeed:=140.0)")
        elif arg in _WITH_VALUE:
            if i + 1 >= len(argv) or argv[i + 1] in ("--ros-args", "--"):
                raise ArgumentError(f"{arg} needs a value")
            value = argv[i + 1]
            i += 1
            if arg in ("-p", "--param"):
                overrides.append(_check_param(arg, value))
            elif arg in ("-r", "--remap"):
                _check_remap(arg, value, out)
            elif arg == "--params-file":
                params_files.append((arg, Path(value)))
            elif arg == "--log-level" and "=" not in value and value.lower() not in (
                    "debug", "info", "warn", "warning", "error", "fatal", "unset"):
                raise ArgumentError(f"--log-level {value!r} is not one of debug, info, warn, "
                                    f"error, fatal")
        elif arg in _FLAGS:
            pass
        else:
            known = sorted(_WITH_VALUE | _FLAGS)
            near = difflib.get_close_matches(arg, known, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f" (known: {', '.join(known)})"
            raise ArgumentError(f"unknown ROS argument {arg!r} after --ros-args{hint}")
        i += 1
    for _, path in params_files:
        out.warnings += _check_params_file(path, out)
    for name in overrides:
        if name not in known_parameter_names():
            out.warnings.append(_unknown(name, f"-p {name}:=..."))
    return out


def _check_param(arg: str, value: str) -> str:
    if ":=" not in value:
        raise ArgumentError(f"{arg} {value!r} is not NAME:=VALUE")
    name, text = value.split(":=", 1)
    if not name:
        raise ArgumentError(f"{arg} {value!r} has no parameter name")
    try:
        load_yaml_text(text, f"{arg} {value}")
    except YamlFileError as exc:
        raise ArgumentError(str(exc)) from exc
    return name.split(":", 1)[-1]   # node:name targets one node; the name is what counts


def _check_remap(arg: str, value: str, out: CheckedArguments) -> None:
    from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
    from rclpy.validate_namespace import validate_namespace
    from rclpy.validate_node_name import validate_node_name

    if ":=" not in value:
        raise ArgumentError(f"{arg} {value!r} is not FROM:=TO")
    src, dst = value.split(":=", 1)
    src = src.split(":", 1)[-1] if src.count(":") == 1 and not src.startswith("__") else src
    try:
        if src == "__ns":
            validate_namespace(dst)
            out.namespace = dst
        elif src in ("__node", "__name"):
            validate_node_name(dst)
            out.node_name = dst
        elif not src or not dst:
            raise ArgumentError(f"{arg} {value!r}: both sides of := must be names")
    except (InvalidNamespaceException, InvalidNodeNameException) as exc:
        reason = str(exc).splitlines()[0]
        raise ArgumentError(f"{arg} {value!r}: {dst!r} is not a valid "
                            f"{'namespace' if src == '__ns' else 'node name'}: {reason}") from exc


def _matches(key: str, out: CheckedArguments) -> bool:
    """Whether a params-file section ``key`` applies to this node (rcl's rules, simplified:
    ``/**``, the node name, or its fully qualified name, with ``*`` wildcards)."""
    import fnmatch

    fqn = (out.namespace.rstrip("/") + "/" + out.node_name) if out.namespace != "/" else "/" + out.node_name
    key = key if key.startswith("/") or key == "**" else "/" + key
    return key in ("/**", "**") or fnmatch.fnmatchcase(fqn, key.replace("/**", "*")) or \
        key.lstrip("/") == out.node_name


def _check_params_file(path: Path, out: CheckedArguments) -> list[str]:
    where = f"--params-file {path}"
    if not path.exists():
        raise ArgumentError(f"{where}: no such file")
    try:
        data = load_yaml_file(path)
    except YamlFileError as exc:
        raise ArgumentError(f"--params-file: {exc}") from exc
    if not isinstance(data, dict) or not data:
        raise ArgumentError(f"{where}: expected a mapping of node names to "
                            f"{{ros__parameters: ...}}, got {type(data).__name__}")
    warnings = []
    for key, section in data.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ArgumentError(f"{where}: section {key!r} has no ros__parameters mapping "
                                f"(rcl's layout is '<node>: {{ros__parameters: {{name: value}}}}')")
        params = section["ros__parameters"]
        if not isinstance(params, dict):
            raise ArgumentError(f"{where}: {key}.ros__parameters is a {type(params).__name__}, "
                                f"not a mapping")
        extra = [k for k in section if k != "ros__parameters"]
        if extra:
            raise ArgumentError(f"{where}: section {key!r} has {extra[0]!r} beside ros__parameters")
        if _matches(str(key), out):
            for name, value in params.items():
                if isinstance(value, dict):
                    raise ArgumentError(f"{where}: {key}.ros__parameters.{name} is a mapping; "
                                        f"sim_node's parameters are not nested")
                if name not in known_parameter_names():
                    warnings.append(_unknown(str(name), f"{where}: {key}"))
    return warnings
