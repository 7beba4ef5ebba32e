"""``flutter-sim psd RUN [--plot F.png] [--json] [--band LO,HI]``: the root-pitch PSD of a
turbulence run written by ``flutter-sim simulate --turbulence ... --out RUN.csv`` (its settings
from RUN.json beside it) against the linear prediction |H(i omega)|^2 Phi_w(omega) sinc^2(omega
h / 2): H from the Roger fits (the transfer function the time model realises), Phi_w the
simulated turbulence model's spectrum, sinc^2 the zero-order hold of its noise. With freeplay
the prediction is that of the linear hinge (s = 0). Reports the octave-band ratios and the
flutter-mode peak with its damping ratio read from the half-power bandwidth."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("psd", help="response PSD of a turbulence run vs the linear prediction",
                              description=__doc__)
    p.add_argument("run", metavar="RUN", help="the CSV of `flutter-sim simulate --out`")
    p.add_argument("--plot", metavar="F.png", help="figure (default: RUN with _psd.png)")
    p.add_argument("--band", default="20,400", metavar="LO,HI",
                   help="octave bands from LO up to HI [Hz] (default 20,400)")
    p.add_argument("--json", action="store_true", help="print JSON")
    return p


def load_run(path):
    """(settings dict, columns dict) of a simulate CSV and its JSON sidecar."""
    import numpy as np

    csv = Path(path)
    meta = csv.with_suffix(".json")
    if not csv.is_file():
        raise FileNotFoundError(f"{csv}: no such run CSV")
    if not meta.is_file():
        raise FileNotFoundError(f"{meta}: the run's settings are missing (write the run with "
                                f"`flutter-sim simulate --out {csv.name}`)")
    settings = json.loads(meta.read_text())
    names = csv.read_text().splitlines()[0].split(",")
    data = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return settings, {n: data[:, i] for i, n in enumerate(names)}


def analyse(settings, cols, band=(20.0, 400.0)) -> dict:
    """The PSD, prediction, octave-band ratios and the peak damping of one run."""
    import numpy as np
    import scipy.signal

    from flutter_sim.analysis import gust_response as gr
    from flutter_sim.config import load_fin_config
    from flutter_sim.dynamics.gusts import fractional_poles, turbulence_generator, zoh_factor
    from flutter_sim.system import build_aeroelastic_model

    if settings.get("turbulence", "none") == "none":
        raise ValueError("the run has no turbulence (simulate --turbulence von_karman|dryden)")
    rate = float(settings["sample_rate_hz"])
    u, rho = float(settings["airspeed_m_s"]), float(settings["density_kg_m3"])
    model = build_aeroelastic_model(load_fin_config(settings.get("config")), settings["basis"],
                                    n_modes=settings.get("modes"))
    pitch = cols["pitch_rad"][int(rate):]                 # the first second: the filter's start
    nper = int(min(2 ** 14, 2 ** np.floor(np.log2(max(pitch.size // 4, 16)))))
    f, psd = scipy.signal.welch(pitch, fs=rate, nperseg=nper)
    lo, hi = band
    fd = np.geomspace(max(0.1, f[1]), 0.999 * rate / 2, 12000)
    om = 2 * np.pi * fd
    # the generator the simulator ran: the noise held over each sample (1 / rate)
    gen = turbulence_generator(settings["turbulence"], settings["sigma_m_s"], settings["length_m"], u,
                               sample_period_s=1.0 / rate,
                               n_fractional=(fractional_poles(settings["length_m"], u, 1.0 / rate)
                                             if settings["turbulence"] == "von_karman" else None))
    zeta = settings.get("damping")
    h = gr.gust_transfer(model, u, rho, om, *gr.rfa_evaluators(model), damping_ratio=zeta) @ \
        model.basis.pitch_row
    pred = np.abs(h) ** 2 * gen.spectrum(om) * zoh_factor(om, 1 / rate) * 2 * np.pi   # per Hz
    bands, sim_b = gr.octave_band_means(f, psd, lo, hi)
    _, pred_b = gr.octave_band_means(fd, pred, lo, hi)
    f_peak, zeta_psd = gr.half_power_damping(f, psd, lo, hi)
    f_peak_pred, zeta_pred = gr.half_power_damping(fd, pred, lo, hi)
    return {"f_hz": f, "psd": psd, "f_pred_hz": fd, "psd_pred": pred, "bands_hz": bands,
            "band_ratio_simulated_over_predicted": (sim_b / pred_b).tolist(),
            "f_peak_hz": f_peak, "zeta": zeta_psd, "f_peak_predicted_hz": f_peak_pred,
            "zeta_predicted": zeta_pred, "airspeed_m_s": u, "resolution_hz": float(f[1] - f[0]),
            "gust_std_m_s": float(np.std(cols["gust_m_s"][int(rate):])) if "gust_m_s" in cols else None}


def run(args) -> int:
    try:
        lo, hi = (float(v) for v in args.band.split(","))
    except ValueError as exc:
        raise ValueError(f"--band {args.band!r}: expected LO,HI in Hz") from exc
    if not 0 < lo < hi:
        raise ValueError(f"--band {args.band!r}: needs 0 < LO < HI")
    settings, cols = load_run(args.run)
    res = analyse(settings, cols, (lo, hi))
    png = args.plot or str(Path(args.run).with_name(Path(args.run).stem + "_psd.png"))
    from flutter_sim.plots.gusts import plot_response_psd

    res["label"] = f"U = {res['airspeed_m_s']:g} m/s"
    plot_response_psd([res], png, title=f"root pitch PSD, {settings['turbulence']} "
                      f"sigma_w = {settings['sigma_m_s']:g} m/s, L_w = {settings['length_m']:g} m")
    out = {k: v for k, v in res.items() if k not in ("f_hz", "psd", "f_pred_hz", "psd_pred")}
    out["plot"] = png
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"psd: {args.run}, U = {res['airspeed_m_s']:g} m/s, resolution {res['resolution_hz']:.3f} Hz")
    for (b0, b1), r in zip(res["bands_hz"], out["band_ratio_simulated_over_predicted"]):
        print(f"  {b0:7.1f} - {b1:7.1f} Hz   simulated / predicted = {r:.3f}")
    print(f"  peak {res['f_peak_hz']:.2f} Hz, damping from the half-power bandwidth "
          f"{100 * res['zeta']:.3f} % (prediction: {res['f_peak_predicted_hz']:.2f} Hz, "
          f"{100 * res['zeta_predicted']:.3f} %)")
    print(f"  plot {png}")
    return 0
