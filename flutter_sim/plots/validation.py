"""Flutter speed index and frequency ratio against Mach: ours beside the experiment (AGARD
445.6). matplotlib is imported lazily (Agg)."""

from __future__ import annotations

from pathlib import Path

from flutter_sim.plots import pyplot, save_figure

__all__ = ["plot_fsi_against_mach"]


def plot_fsi_against_mach(rows: list[dict], path: str | Path, title: str = "") -> Path:
    """rows: flutter_sim.analysis.agard445.validate's output (mach, flutter_speed_index,
    frequency_ratio, experiment{...}). Two panels: FSI and omega_f / omega_alpha against M."""
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    m = [r["mach"] for r in rows]
    for a, key, label in ((ax[0], "flutter_speed_index", "flutter speed index U_f / (b_s ω_α √μ)"),
                          (ax[1], "frequency_ratio", "frequency ratio ω_f / ω_α")):
        a.plot(m, [r["experiment"][key] for r in rows], "ko", label="experiment (Yates 1987)")
        a.plot(m, [r[key] if r[key] is not None else float("nan") for r in rows], "s-",
               color="C0", label="ours: p-k, doublet lattice")
        a.set_xlabel("Mach number")
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
