"""Figures of the parameter sweeps in the paper's layout: Fig. 9 (regime map, gap/amplitude
ratio against airspeed) and Fig. 10 (divergent flutter speed against gap ratio, the linear
flutter speed dashed). matplotlib is imported lazily, on the Agg backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flutter_sim.plots import pyplot, save_figure

from flutter_sim.analysis.regimes import REGIMES

__all__ = ["plot_regime_map", "plot_divergence", "REGIME_STYLE"]

#: colour and marker of each regime on the map
REGIME_STYLE = {
    "damped": ("tab:blue", "o"),
    "lco": ("tab:green", "s"),
    "chaotic": ("tab:orange", "^"),
    "divergent": ("tab:red", "x"),
    "quasi_periodic": ("tab:purple", "D"),
    "forced": ("tab:gray", "+"),
}
_LABEL = {"damped": "damped", "lco": "limit cycle", "chaotic": "chaotic",
          "divergent": "flutter (divergent)", "quasi_periodic": "quasi-periodic",
          "forced": "forced"}


def plot_regime_map(result, path: str | Path, title: str | None = None) -> Path:
    """Fig. 9: one marker per case, gap/amplitude ratio s/alpha0 on x, airspeed on y; result is
    a flutter_sim.analysis.sweep.RegimeMap. Writes a PNG and returns its path."""
    plt = pyplot()
    grid = result.regime_grid()
    g, u = np.meshgrid(result.gap_ratios, result.airspeeds_m_s, indexing="ij")
    fig, ax = plt.subplots(figsize=(7, 5.5))
    for regime in REGIMES:
        sel = grid == regime
        colour, marker = REGIME_STYLE[regime]
        ax.scatter(g[sel], u[sel], c=colour, marker=marker, s=36, label=_LABEL[regime],
                   linewidths=1.2)
    ax.set_xlabel("gap/amplitude ratio s/alpha0")
    ax.set_ylabel("airspeed [m/s]")
    a0 = result.settings.alpha0_rad
    st = result.settings
    span = (f"settled, {st.duration_s:g}-{st.max_duration_s:g} s" if st.settling
            else f"{st.duration_s:g} s")
    ax.set_title(title or f"parameter map (alpha0 = {np.degrees(a0):g} deg, {span})")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=4, fontsize=8, frameon=False)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_divergence(curve, path: str | Path, title: str | None = None) -> Path:
    """Fig. 10: divergent flutter speed against gap ratio (a flutter_sim.analysis.sweep.DivergenceCurve),
    with the linear flutter speed as a dashed line when known. Writes a PNG, returns its path."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 5))
    g = np.asarray(curve.gap_ratios)
    u = np.asarray(curve.speeds_m_s)
    ok = np.isfinite(u)
    ax.plot(g[ok], u[ok], "o-", color="tab:red", label="nonlinear (divergent flutter)")
    if np.any(~ok):
        top = curve.speed_range_m_s[1]
        ax.plot(g[~ok], np.full(np.count_nonzero(~ok), top), "^", color="tab:red", mfc="none",
                label=f"not divergent up to {top:g} m/s")
    lin = curve.linear_flutter_speed_m_s
    if np.isfinite(lin):
        ax.axhline(lin, color="k", ls="--", lw=1.0, label=f"linear flutter {lin:.1f} m/s")
    ax.set_xlabel("gap/amplitude ratio s/alpha0")
    ax.set_ylabel("divergent flutter speed [m/s]")
    ax.set_title(title or "divergent flutter speed of the linear and nonlinear model")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    return save_figure(fig, path)
