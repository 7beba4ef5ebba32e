"""ament_python package flutter_sim: installs with pip or colcon."""

import os
import subprocess
import sys
from glob import glob

from setuptools import find_packages, setup
from setuptools.command.install import install

package_name = "flutter_sim"


class InstallAndPrecompile(install):
    """install, then compile the integrator's numba kernels into the installed package
    (flutter_sim/cli/precompile.py), so the first run after a colcon build needs no compile. Skipped
    inside a wheel build (the cache would point at the build tree)."""

    def run(self):
        super().run()
        lib = os.path.abspath(self.install_lib)
        if "bdist" in lib.split(os.sep) or os.environ.get("FLUTTER_SIM_NO_PRECOMPILE"):
            return
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [lib] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        fin = os.path.join(os.path.abspath(self.install_data), "share", package_name, "config",
                           "fin.yaml")
        print(f"precompiling the numba kernels in {lib}")
        # from inside lib: "python -m" puts the working directory first on sys.path, and the
        # source tree (where setup.py runs) must not be the package that gets compiled
        subprocess.run([sys.executable, "-m", "flutter_sim.cli.precompile", fin], env=env, cwd=lib,
                       check=False)


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["flutter_sim", "flutter_sim.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml", "LICENSE"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.csv")
         + glob("config/*.xml")),
        ("share/" + package_name + "/config/test_cards", glob("config/test_cards/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py") + glob("launch/*.launch.xml")),
    ],
    install_requires=[
        "numpy",
        "scipy",
        "pyyaml",
        "matplotlib",
        "tqdm",
        "threadpoolctl",
        "panelaero==2025.8",
        "mcap",
        "mcap-ros2-support",
        "zstandard",   # MCAP chunk compression (bag/recorder.py)
        "lz4",
        "foxglove-sdk",   # flutter-sim view: Foxglove's WebSocket protocol
        "rosbags",
        "dask[distributed]",
        "numba>=0.68.1",
    ],
    # Nastran decks and OP2 files (structure/bdf.py, imported_modes.py). Not in install_requires:
    # pyNastran 1.4.1, the newest release, declares numpy < 2, and pip would downgrade numpy
    # to 1.26 for it; it runs on numpy 2 (structure/nastran.py), so install it without its pins:
    #   pip install --no-deps pyNastran==1.4.1 cpylog docopt-ng colorama   (the Makefile does)
    extras_require={"nastran": ["pyNastran==1.4.1", "cpylog", "docopt-ng", "colorama"]},
    cmdclass={"install": InstallAndPrecompile},
    zip_safe=True,
    maintainer="flutter_sim maintainers",
    maintainer_email="maintainers@flutter-sim.invalid",
    description="Nonlinear aeroelastic simulation of a flexible control fin with root freeplay, on ROS 2.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "sim_node = flutter_sim.ros.node:main",
            "flutter-sim = flutter_sim.cli:main",
            "flutter_monitor = flutter_sim.ros.monitor_node:main",
        ],
    },
)
