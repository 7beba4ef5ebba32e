"""Our SSI-cov (flutter_sim/monitor/ssi.py) against pyoma-2's SSI-cov (PyPI ``pyoma-2``):
accuracy and speed on the same records, with the machine calibration.

    python bench/bench_ssi_pyoma.py [--pyoma-python PATH]

Records: (a) a known 2-DOF modal system (80 Hz / 3 %, 120 Hz / 1 %) under white force noise,
60 s at 500 Hz (the generator of tests/test_monitor.py); (b) the fin at 120 m/s in von Karman
turbulence (1 m/s), 19 s band-passed 20-220 Hz and decimated to 500 Hz (what the monitor
identifies at a point). Both methods: 40 block rows, orders up to 40. pyoma-2 pulls in
pandas, scikit-learn, pydantic, openpyxl and more, so it is evaluated in a separate venv:
``--pyoma-python`` is that venv's interpreter (pyoma-2 installed there); this script then runs
itself in it on the saved records.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))


def _records(path: Path) -> dict:
    from scipy import signal

    sys.path.insert(0, str(HERE.parent / "tests"))
    from test_monitor import _two_dof_response

    from flutter_sim.analysis.flutter import aeroelastic_modes
    from flutter_sim.config import load_fin_config
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator
    from flutter_sim.system import build_aeroelastic_model

    y2 = _two_dof_response((80.0, 120.0), (0.03, 0.01), 500.0, 60_000, seed=7)
    m = build_aeroelastic_model(load_fin_config(None), "fm")
    sim = Simulator(m, FlightCondition(120.0, 1.225, mach=m.mach_at(120.0)), sample_rate_hz=2000)
    sim.set_turbulence("von_karman", 1.0, 50.0, 3)
    b = sim.advance(40_000)
    y = np.column_stack([b.pitch_rad] + [s.normal_accel_m_s2 for s in b.sensors.values()])[2000:]
    sos = signal.butter(4, [20, 220], btype="bandpass", fs=2000, output="sos")
    yf = signal.sosfilt(sos, y, axis=0)[::4]
    yf = yf / yf.std(axis=0)
    truth = aeroelastic_modes(m, 120.0, 1.225)[:2]
    np.savez(path, two_dof=y2, fin=yf)
    return {"two_dof": [(80.0, 0.03), (120.0, 0.01)],
            "fin": [(t.frequency_hz, t.damping_ratio) for t in truth]}


def _ours(path: Path, truth: dict) -> dict:
    from flutter_sim.monitor.ssi import ssi_cov, stable_modes

    d = np.load(path)
    out = {}
    for name in ("two_dof", "fin"):
        t0 = time.perf_counter()
        modes = stable_modes(ssi_cov(d[name], 1 / 500.0, 40, 40, f_range_hz=(20, 240)))
        wall = time.perf_counter() - t0
        out[name] = {"wall_s": wall, "modes": [
            (lambda m: (m.frequency_hz, m.damping_ratio))(min(modes, key=lambda m: abs(m.frequency_hz - f)))
            for f, _ in truth[name]]}
    return out


def _pyoma(path: Path, truth: dict) -> dict:
    from pyoma2.algorithms import SSI
    from pyoma2.setup import SingleSetup

    d = np.load(path)
    out = {}
    for name in ("two_dof", "fin"):
        t0 = time.perf_counter()
        setup = SingleSetup(d[name], fs=500.0)
        alg = SSI(name="ssicov", method="cov", br=40, ordmax=40)
        setup.add_algorithms(alg)
        setup.run_by_name("ssicov")
        # order_in="find_min" (the lowest stable order) finds no pole with pyoma-2's default
        # stability criteria on these records: the highest order, as ours reports it
        setup.mpe("ssicov", sel_freq=[f for f, _ in truth[name]], order_in=40)
        wall = time.perf_counter() - t0
        res = setup["ssicov"].result
        out[name] = {"wall_s": wall, "modes": [(float(f), float(z)) for f, z in zip(res.Fn, res.Xi)]}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pyoma-python", help="interpreter of a venv with pyoma-2")
    ap.add_argument("--pyoma-part", nargs=2, metavar=("NPZ", "TRUTH_JSON"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.pyoma_part:
        print(json.dumps(_pyoma(Path(args.pyoma_part[0]), json.loads(Path(args.pyoma_part[1]).read_text()))))
        return 0
    from threadpoolctl import threadpool_limits

    from _calibration import calibration

    cal = calibration()
    print(f"calibration: reference {cal['reference_s']:.3f} s")
    tmp = Path(tempfile.mkdtemp(prefix="bench_ssi_"))
    npz = tmp / "records.npz"
    truth = _records(npz)
    (tmp / "truth.json").write_text(json.dumps(truth))
    with threadpool_limits(1):
        results = {"flutter_sim": _ours(npz, truth)}
    if args.pyoma_python:
        r = subprocess.run([args.pyoma_python, __file__, "--pyoma-part", str(npz),
                            str(tmp / "truth.json")], capture_output=True, text=True,
                           env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                                "PATH": "/usr/bin:/bin"})
        if r.returncode == 0:
            results["pyoma-2"] = json.loads(r.stdout.strip().splitlines()[-1])
        else:
            print(r.stderr[-2000:])
    for lib, res in results.items():
        for name, r in res.items():
            errs = [f"{f:.2f} Hz ({100 * (f / ft - 1):+.2f} %), zeta {z:.4f} ({100 * (z / zt - 1):+.1f} %)"
                    for (f, z), (ft, zt) in zip(r["modes"], truth[name])]
            print(f"{lib:<11} {name:<7} {r['wall_s']:.3f} s ({r['wall_s'] / cal['reference_s']:.2f} x "
                  f"reference): " + "; ".join(errs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
