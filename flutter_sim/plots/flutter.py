"""Figures of the linear flutter analysis: V-g and V-f diagrams, root locus of Eq. (18).

matplotlib is imported lazily, on the Agg backend. Inputs are flutter_sim.analysis.flutter.FlutterResult
objects (their ``curves``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flutter_sim.plots import pyplot, save_figure

__all__ = ["plot_vg", "plot_root_locus", "plot_flutter"]


def _mark(ax_g, ax_f, result) -> None:
    if result.found:
        ax_g.axvline(result.speed_m_s, color="k", ls=":", lw=0.8)
        ax_g.plot([result.speed_m_s], [0.0], "ko", ms=5)
        ax_f.axvline(result.speed_m_s, color="k", ls=":", lw=0.8)
        ax_f.plot([result.speed_m_s], [result.frequency_hz], "ko", ms=5,
                  label=f"flutter {result.speed_m_s:.1f} m/s, {result.frequency_hz:.1f} Hz")
        ax_f.legend(loc="best", fontsize=8)


def plot_vg(result, path: str | Path, speed_max_m_s: float | None = None,
            title: str | None = None) -> Path:
    """V-g (damping against airspeed) over V-f (frequency against airspeed), one line per
    branch, for a 'vg' or 'pk' FlutterResult; writes a PNG and returns its path."""
    if result.method not in ("vg", "pk"):
        raise ValueError(f"plot_vg needs a 'vg' or 'pk' result, got {result.method!r}")
    plt = pyplot()
    c = result.curves
    g = np.asarray(c["damping_g"])
    f = np.asarray(c["frequency_hz"])
    u = np.asarray(c["airspeed_m_s"])
    if u.ndim == 1:
        u = np.repeat(u[:, None], g.shape[1], axis=1)
    if speed_max_m_s is None:
        speed_max_m_s = 2.0 * result.speed_m_s if result.found else float(np.nanmax(u))
    fig, (ax_g, ax_f) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for j in range(g.shape[1]):
        keep = np.isfinite(u[:, j]) & (u[:, j] <= speed_max_m_s)
        order = np.argsort(u[keep, j])
        ax_g.plot(u[keep, j][order], g[keep, j][order], lw=1.0, label=f"branch {j + 1}")
        ax_f.plot(u[keep, j][order], f[keep, j][order], lw=1.0)
    ax_g.axhline(0.0, color="0.5", lw=0.6)
    lim = np.nanmax(np.abs(g[np.isfinite(g) & (u <= speed_max_m_s)])) if np.any(np.isfinite(g)) else 1.0
    ax_g.set_ylim(-min(lim, 1.0) * 1.05, min(lim, 1.0) * 1.05)
    ax_g.set_ylabel("damping g")
    ax_f.set_ylabel("frequency [Hz]")
    ax_f.set_xlabel("airspeed [m/s]")
    ax_f.set_xlim(0.0, speed_max_m_s)
    ax_g.legend(loc="lower left", fontsize=7, ncol=3)
    _mark(ax_g, ax_f, result)
    fig.suptitle(title or f"{'V-g' if result.method == 'vg' else 'p-k'}: V-g and V-f diagrams "
                 f"(rho = {result.air_density_kg_m3:g} kg/m^3)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_root_locus(result, path: str | Path, frequency_max_hz: float | None = None,
                    title: str | None = None) -> Path:
    """Poles of the linear state space against airspeed (an 'eig' FlutterResult): real part
    [1/s] against frequency [Hz], coloured by airspeed; writes a PNG and returns its path."""
    if result.method != "eig":
        raise ValueError(f"plot_root_locus needs an 'eig' result, got {result.method!r}")
    plt = pyplot()
    us = np.asarray(result.curves["airspeed_m_s"])
    poles = np.asarray(result.curves["poles"])
    keep = poles.imag > 0.0  # the upper half plane: each oscillatory pair once
    uu = np.repeat(us[:, None], poles.shape[1], axis=1)[keep]
    pr, pf = poles.real[keep], poles.imag[keep] / (2 * np.pi)
    if frequency_max_hz is None:
        frequency_max_hz = 3.0 * result.frequency_hz if result.found else float(np.max(pf, initial=1.0))
    sel = pf <= frequency_max_hz
    fig, ax = plt.subplots(figsize=(7, 5))
    sc = ax.scatter(pr[sel], pf[sel], c=uu[sel], s=4, cmap="viridis")
    fig.colorbar(sc, ax=ax, label="airspeed [m/s]")
    ax.axvline(0.0, color="0.4", lw=0.7)
    if result.found:
        ax.plot([0.0], [result.frequency_hz], "r*", ms=10,
                label=f"flutter {result.speed_m_s:.2f} m/s, {result.frequency_hz:.1f} Hz")
        ax.legend(loc="best", fontsize=8)
    real_sel = pr[sel]
    if real_sel.size:
        lo = np.percentile(real_sel, 2.0)
        ax.set_xlim(min(lo, -1.0) * 1.1, max(np.max(real_sel), 1.0) * 1.5)
    ax.set_xlabel("real part [1/s]")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(title or "root locus of the linear Eq. (18) state space")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_flutter(result, path: str | Path, **kwargs) -> Path:
    """V-g/V-f for 'vg' and 'pk' results, root locus for 'eig'."""
    if result.method == "eig":
        return plot_root_locus(result, path, **kwargs)
    return plot_vg(result, path, **kwargs)


