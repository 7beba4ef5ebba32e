"""The package builds with colcon as an ament_python package, installing the console script
where ``ros2 run flutter_sim sim_node`` looks (install/flutter_sim/lib/flutter_sim/sim_node)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

PACKAGE_FILES = ("package.xml", "setup.py", "setup.cfg", "LICENSE")
PACKAGE_DIRS = ("resource", "flutter_sim", "config", "launch")


def test_colcon_build_installs_sim_node(tmp_path, repo_root):
    src = tmp_path / "ws" / "src" / "flutter_sim"
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        shutil.copy2(repo_root / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in PACKAGE_DIRS:
        shutil.copytree(repo_root / name, src / name, ignore=ignore)
    venv_bin = Path(sys.executable).parent
    env = dict(os.environ, PATH=f"{venv_bin}{os.pathsep}{os.environ.get('PATH', '')}",
               PYTHONDONTWRITEBYTECODE="1")
    ws = tmp_path / "ws"
    out = subprocess.run([str(venv_bin / "colcon"), "build", "--event-handlers",
                          "console_direct-"],
                         cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    install = ws / "install" / "flutter_sim"
    script = install / "lib" / "flutter_sim" / "sim_node"
    assert script.is_file() and os.access(script, os.X_OK)
    assert "'console_scripts', 'sim_node'" in script.read_text()
    assert (install / "share" / "flutter_sim" / "package.xml").is_file()
    assert "Apache License" in (install / "share" / "flutter_sim" / "LICENSE").read_text()
    assert (install / "share" / "flutter_sim" / "config" / "sim_node.yaml").is_file()
    assert (install / "share" / "flutter_sim" / "config" / "fin.yaml").is_file()
    # where `ros2 launch flutter_sim <file>` looks
    for name in ("sim_node.launch.py", "sim_node.launch.xml", "two_fins.launch.py"):
        assert (install / "share" / "flutter_sim" / "launch" / name).is_file(), name
    assert (install / "share" / "ament_index" / "resource_index" / "packages"
            / "flutter_sim").is_file()


def test_installed_sim_node_runs_from_the_install_space(tmp_path, repo_root):
    """What ``ros2 run flutter_sim sim_node`` does after ``. install/setup.sh``: the node
    starts, reads the fin model from the package's share directory and ends after duration_s."""
    test_colcon_build_installs_sim_node(tmp_path, repo_root)
    ws = tmp_path / "ws"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(int(os.environ.get("FLUTTER_SIM_TEST_DOMAIN_BASE", "60")) + 35),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    cmd = (". install/setup.sh && exec install/flutter_sim/lib/flutter_sim/sim_node "
           "--ros-args -p duration_s:=0.2 -p record:=false")
    out = subprocess.run(["sh", "-c", cmd], cwd=ws, env=env, capture_output=True, text=True,
                         timeout=120)
    log = out.stdout + out.stderr
    assert out.returncode == 0, log[-3000:]
    assert "duration_s 0.2 reached" in log
    assert str(ws / "install" / "flutter_sim" / "share" / "flutter_sim" / "config" / "fin.yaml") in log
