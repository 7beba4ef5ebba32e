"""Regenerate every figure of docs/validation.md (and the README's) into docs/figures/ (about a
minute on 2 cores).

    .venv/bin/python docs/make_figures.py

Each figure comes from the `flutter-sim` commands a user would run, except the Figs. 5-8
panel grid, which stacks the paper's twelve time histories (rows: gap ratio s/alpha0 = 0,
0.05, 0.2, 1.0; columns: the paper's airspeeds) in one picture.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from flutter_sim.cli import main as flutter_sim
from flutter_sim.config import load_fin_config
from flutter_sim.dynamics.nonlinearity import Freeplay, Linear
from flutter_sim.dynamics.simulator import FlightCondition, simulate
from flutter_sim.system import build_aeroelastic_model

OUT = Path(__file__).resolve().parent / "figures"

#: the paper's Figs. 5-8: gap ratio -> airspeeds [m/s] (lee_kim_1995.yaml, time_responses)
PAPER_CASES = {0.0: (135, 140, 145), 0.05: (130, 135, 140), 0.2: (140, 150, 155), 1.0: (140, 150, 160)}
ALPHA0_DEG = 0.1


def paper_time_histories(path: Path, duration_s: float = 2.0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = build_aeroelastic_model(load_fin_config(), "fm")
    alpha0 = np.deg2rad(ALPHA0_DEG)
    k_alpha = model.basis.k_alpha
    fig, axes = plt.subplots(len(PAPER_CASES), 3, figsize=(14, 11), sharex=True)
    for row, (gap, speeds) in zip(axes, PAPER_CASES.items()):
        for ax, speed in zip(row, speeds):
            law = Freeplay(k_alpha, gap * alpha0) if gap > 0 else Linear(k_alpha)
            block = simulate(model, FlightCondition(float(speed), 1.225), law,
                             duration_s=duration_s, initial_pitch_rad=alpha0)
            ax.plot(block.time_s, np.rad2deg(block.pitch_rad), lw=0.5)
            if gap > 0:
                ax.axhspan(-gap * ALPHA0_DEG, gap * ALPHA0_DEG, color="0.85", zorder=0)
            end = " (diverged)" if block.diverged else ""
            ax.set_title(f"s/alpha0 = {gap:g}, U = {speed} m/s{end}", fontsize=10)
            ax.grid(alpha=0.3)
        row[0].set_ylabel("root pitch [deg]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Root pitch histories, alpha0 = 0.1 deg rigid pitch (paper Figs. 5-8); grey: freeplay band")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def turbulence_psd(path: Path, airspeeds=(110.0, 125.0, 138.0), duration_s: float = 200.0) -> list:
    """Root-pitch PSD under von Karman turbulence (sigma_w 1 m/s, L_w 50 m, seed 3) at three
    speeds approaching flutter, against |H|^2 Phi_w; the flutter mode's damping read from each
    PSD's half-power bandwidth beside the state-space eigenvalue's. Returns the rows."""
    from flutter_sim.cli.psd import analyse
    from flutter_sim.dynamics.simulator import Simulator
    from flutter_sim.dynamics.statespace import aeroelastic_state_space, linearized_matrix
    from flutter_sim.plots.gusts import plot_response_psd
    from flutter_sim.system import build_aeroelastic_model

    model = build_aeroelastic_model(load_fin_config(), "fm")
    curves, rows = [], []
    for u in airspeeds:
        sim = Simulator(model, FlightCondition(u, 1.225), None, 2000.0, 0.0)
        sim.set_turbulence("von_karman", 1.0, 50.0, 3)
        blk = sim.advance(int(duration_s * 2000))
        settings = {"turbulence": "von_karman", "sigma_m_s": 1.0, "length_m": 50.0,
                    "sample_rate_hz": 2000.0, "airspeed_m_s": u, "density_kg_m3": 1.225,
                    "basis": "fm", "modes": None, "config": None, "damping": None}
        res = analyse(settings, {"pitch_rad": blk.pitch_rad, "gust_m_s": blk.gust_m_s},
                      (60.0, 200.0))
        ev = np.linalg.eigvals(linearized_matrix(aeroelastic_state_space(model, u, 1.225),
                                                 model.basis.k_alpha))
        lam = ev[np.argmin(np.abs(np.abs(ev.imag) / (2 * np.pi) - res["f_peak_hz"]))]
        res["label"] = f"U = {u:g} m/s"
        res["zeta_eigenvalue"] = float(-lam.real / abs(lam))
        curves.append(res)
        rows.append({"airspeed_m_s": u, "f_peak_hz": res["f_peak_hz"], "zeta_psd": res["zeta"],
                     "zeta_eigenvalue": float(-lam.real / abs(lam)),
                     "f_eigenvalue_hz": float(abs(lam.imag) / (2 * np.pi))})
        print(rows[-1], file=sys.stderr)
    plot_response_psd(curves, path, title="root pitch, von Karman turbulence sigma_w 1 m/s, "
                      "L_w 50 m; flutter at 140.4 m/s")
    return rows


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    steps = [
        ["modes", "--plot", str(OUT / "modes.png")],
        ["flutter", "--method", "vg", "--plot", str(OUT / "vg.png")],
        ["flutter", "--method", "eig", "--plot", str(OUT / "root_locus.png")],
        ["rfa", "--plot", str(OUT / "rfa.png")],
        ["simulate", "--airspeed", "150", "--freeplay-deg", "0.02", "--alpha0-deg", "0.1",
         "--duration", "2", "--plot", str(OUT / "sim_chaos.png")],
        ["sweep", "--airspeeds", "120:160:2.5", "--gap-ratios", "0:1:0.1", "--duration", "2",
         "--lyapunov-map", "--no-progress", "--out", str(OUT / "fig9")],
        ["sweep", "--escape", "--airspeeds", "140.5:175:0.5", "--gap-ratios",
         "0,0.05,0.1,0.2,0.3,0.4,0.5,0.6,0.8,1.0", "--initial-conditions", "5", "--record", "8",
         "--no-progress", "--out", str(OUT / "fig10")],
        ["bifurcation", "--gap-ratio", "0.2", "--airspeeds", "138:156:0.25", "--duration", "4",
         "--no-progress", "--out", str(OUT / "bifurcation_gap0.2.png")],
        ["bifurcation", "--gap-ratio", "1.0", "--airspeeds", "138:166:0.25", "--duration", "4",
         "--no-progress", "--out", str(OUT / "bifurcation_gap1.0.png")],
        ["lyapunov", "--airspeed", "150", "--gap-ratio", "1.0", "--duration", "8",
         "--plot", str(OUT / "lyapunov_150_gap1.0.png")],
        ["validate", "agard445_6", "--plot", str(OUT / "agard445_6_fsi.png")],
    ]
    for argv in steps:
        print("flutter-sim", " ".join(argv), file=sys.stderr)
        rc = flutter_sim(argv + ["--json"] if argv[0] in ("flutter", "simulate", "lyapunov",
                                                          "bifurcation") else argv)
        if rc:
            return rc
    paper_time_histories(OUT / "time_histories.png")
    turbulence_psd(OUT / "turbulence_psd.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
