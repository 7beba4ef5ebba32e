"""Compile the exact integrator's numba kernels ahead of the first run.

``python -m flutter_sim.cli.precompile`` builds the packaged default fin (without touching the aero
cache) and runs ``dynamics.simulator.warm_up`` on it once: numba compiles every kernel the node
uses and caches the machine code beside the installed sources (``cache=True``). The colcon/pip
install step of setup.py runs it, so the first ``ros2 run flutter_sim sim_node`` after a build
loads the kernels (~0.2 s) instead of compiling them (several seconds, 35 s on a slow machine).
Prints the time it took; exits 0 even when it cannot warm (a warm-up is an optimisation, the
node compiles on first use then).
"""

from __future__ import annotations

import sys
import time


def main(argv: list[str] | None = None) -> int:
    """``python -m flutter_sim.cli.precompile [FIN_YAML]`` (default: the packaged fin.yaml)."""
    argv = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    try:
        from flutter_sim.config import default_fin_config_path, load_fin_config
        from flutter_sim.dynamics.simulator import warm_up
        from flutter_sim.system import build_aeroelastic_model

        path = argv[0] if argv else default_fin_config_path()
        model = build_aeroelastic_model(load_fin_config(path), "fm", cache_dir=False)
        warm_up(model)
    except Exception as exc:   # noqa: BLE001 - an optimisation must not fail an install
        print(f"flutter_sim.cli.precompile: kernels not precompiled ({exc}); the first run compiles "
              f"them", file=sys.stderr)
        return 0
    print(f"flutter_sim.cli.precompile: numba kernels compiled in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
