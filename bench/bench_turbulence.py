"""Turbulence shaping filters against the exact von Karman and Dryden spectra (issue 15).

Prints, per model ('von_karman', 'dryden', 'von_karman_campbell') at one condition (default
U = 120 m/s, L_w = 50 m, sigma_w = 1 m/s, 2 kHz):

* ``exact``: band power / Phi_w in 6 log bands from 0.1 Hz to 0.4 x the sample rate, with
  no estimator: ``continuous`` is the time-averaged spectrum of w_g(t) the fin sees
  (|H|^2 sinc^2 / pi, the hold included), ``sampled`` the exact spectrum of the samples
  w_g(k dt) (GustGenerator.sampled_spectrum: hold and aliasing); sigma of the samples (the
  discrete Lyapunov equation) over the requested sigma;
* ``welch``: the same bands from scipy.signal.welch of seeded records (default 20 seeds of
  300 s), mean / min / max over the seeds, and sigma = std of the samples (mean, min, max);
* ``build_ms``: the time to build the filter (the simulator rebuilds it at each airspeed
  step of a ramp), and the simulator's samples per second with this filter on the fin (FM
  basis, linear hinge; best of 5 rounds of 10 000 samples, the models in turn) with that
  times the calibration workload's reference_s (bench/_calibration.py), so machines compare.

Phi_w is written out here from MIL-F-8785C (1980), Sec. 3.7.2 (one-sided in omega [rad/s],
integral sigma^2), independently of flutter_sim.dynamics.gusts.

    .venv/bin/python bench/bench_turbulence.py [--airspeed 120] [--length 50] [--rate 2000]
        [--seeds 20] [--duration 300] [--figure docs/figures/turbulence/filter_accuracy.png]
        [--fit-compensator] [--no-sim]

``--fit-compensator`` re-derives gusts.ZOH_COMPENSATOR (least squares, scipy) and prints it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.signal

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flutter_sim.dynamics import gusts  # noqa: E402

MODELS = ("von_karman", "dryden", "von_karman_campbell")


def phi_w(model: str, omega, sigma: float, length: float, airspeed: float) -> np.ndarray:
    """MIL-F-8785C vertical spectra, one-sided per rad/s: von Karman
    sigma^2 L/(pi U) (1 + 8/3 (1.339 L w/U)^2) / (1 + (1.339 L w/U)^2)^(11/6), Dryden
    sigma^2 L/(pi U) (1 + 3 (L w/U)^2) / (1 + (L w/U)^2)^2."""
    om = np.asarray(omega, dtype=float)
    if model == "dryden":
        x = (length * om / airspeed) ** 2
        return sigma ** 2 * length / (np.pi * airspeed) * (1 + 3 * x) / (1 + x) ** 2
    x = (1.339 * length * om / airspeed) ** 2
    return sigma ** 2 * length / (np.pi * airspeed) * (1 + 8 / 3 * x) / (1 + x) ** (11 / 6)


def log_bands(f_lo: float, f_hi: float, n: int = 6) -> np.ndarray:
    return np.geomspace(f_lo, f_hi, n + 1)


def band_ratios(f_hz, psd_hz, edges, model, sigma, length, airspeed) -> np.ndarray:
    """Band power of a one-sided PSD per Hz over the band integral of Phi_w (per Hz)."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f_hz >= lo) & (f_hz < hi)
        got = np.trapezoid(psd_hz[sel], f_hz[sel])
        want = np.trapezoid(2 * np.pi * phi_w(model, 2 * np.pi * f_hz[sel], sigma, length,
                                              airspeed), f_hz[sel])
        out.append(got / want)
    return np.array(out)


def generator(model, sigma, length, airspeed, rate):
    h = 1.0 / rate
    return gusts.turbulence_generator(model, sigma, length, airspeed, sample_period_s=h)


def exact_table(model, sigma, length, airspeed, rate, edges) -> dict:
    import scipy.linalg

    h = 1.0 / rate
    gen = generator(model, sigma, length, airspeed, rate)
    f = np.geomspace(edges[0], edges[-1], 6000)
    om = 2 * np.pi * f
    cont = 2 * np.pi * gen.spectrum(om) * gusts.zoh_factor(om, h)
    samp = 2 * np.pi * gen.sampled_spectrum(om, h)
    phi, gamma = gusts.discretize(gen, h)
    cov = scipy.linalg.solve_discrete_lyapunov(phi, np.outer(gamma, gamma) / h)
    c = gen.rows[0]
    return {"continuous": band_ratios(f, cont, edges, model.replace("_campbell", ""), sigma,
                                      length, airspeed).round(4).tolist(),
            "sampled": band_ratios(f, samp, edges, model.replace("_campbell", ""), sigma,
                                   length, airspeed).round(4).tolist(),
            "sigma_samples_over_request": round(float(np.sqrt(c @ cov @ c)) / sigma, 4),
            "states": gen.n_states}


def welch_table(model, sigma, length, airspeed, rate, edges, seeds, duration) -> dict:
    h = 1.0 / rate
    gen = generator(model, sigma, length, airspeed, rate)
    n = int(round(duration * rate))
    skip = int(rate * 20 * length / airspeed) + int(rate)   # the filter's start from rest
    ratios, sig = [], []
    for seed in range(seeds):
        eta = gusts.noise_stream(seed).standard_normal(n + skip) / np.sqrt(h)
        w = gusts.gust_velocity_samples(gen, eta, h)[skip:]
        fw, pw = scipy.signal.welch(w, fs=rate, nperseg=2 ** 16)   # 0.03 Hz bins
        ratios.append(band_ratios(fw, pw, edges, model.replace("_campbell", ""), sigma, length,
                                  airspeed))
        sig.append(np.std(w) / sigma)
    r = np.array(ratios)
    return {"mean": r.mean(0).round(4).tolist(), "min": r.min(0).round(4).tolist(),
            "max": r.max(0).round(4).tolist(),
            "sigma_mean": round(float(np.mean(sig)), 4), "sigma_min": round(float(np.min(sig)), 4),
            "sigma_max": round(float(np.max(sig)), 4)}


def sim_speeds(models, length, airspeed, rate, rounds: int = 5) -> dict:
    """Samples per wall second of the Simulator with each model's turbulence on the fin (FM
    basis, linear hinge), best of ``rounds`` rounds of 10 000 samples taken in turn, so that a
    busy spell of the shared machine hits every model alike."""
    from flutter_sim import config
    from flutter_sim.dynamics.nonlinearity import Linear
    from flutter_sim.dynamics.simulator import FlightCondition, Simulator
    from flutter_sim.system import build_aeroelastic_model

    m = build_aeroelastic_model(config.load_fin_config(), "fm")
    sims = {}
    for model in models:
        sim = Simulator(m, FlightCondition(airspeed), Linear(m.basis.k_alpha), rate, 0.0)
        sim.set_turbulence(model, 1.0, length, 0)
        sim.advance(200)
        sims[model] = sim
    best = dict.fromkeys(models, np.inf)
    for _ in range(rounds):
        for model, sim in sims.items():
            t0 = time.perf_counter()
            sim.advance(10_000)
            best[model] = min(best[model], time.perf_counter() - t0)
    return {model: 10_000 / t for model, t in best.items()}


def fit_compensator(top: float = gusts.BAND_TOP) -> dict:
    """Least squares for C(s dt) = (1 + (s dt/wz)^2) / ((1 + 2 z1 s dt/w1 + (s dt/w1)^2)
    (1 + 2 z2 s dt/w2 + (s dt/w2)^2)): log(|C|^2 sinc^2) = 0 up to top x the sample rate,
    plus (weight 0.1) the power it passes at the aliases of 0.025 .. 0.4 x the rate, for a
    flat spectrum (the worst case: a short scale length)."""
    from scipy.optimize import least_squares

    def c2(nu, q):
        s = 1j * nu
        wz, w1, z1, w2, z2 = np.exp(q[0]), np.exp(q[1]), q[2], np.exp(q[3]), q[4]
        v = (1 + (s / wz) ** 2) / ((1 + 2 * z1 * s / w1 + (s / w1) ** 2)
                                   * (1 + 2 * z2 * s / w2 + (s / w2) ** 2))
        return np.abs(v) ** 2

    def sinc2(nu):
        return np.sinc(nu / (2 * np.pi)) ** 2

    nu_in = np.linspace(1e-3, 2 * np.pi * top, 300)
    nu_al = np.linspace(0.05 * np.pi, 0.8 * np.pi, 100)

    def res(q):
        alias = sum(c2(2 * np.pi * k + sg * nu_al, q) * sinc2(2 * np.pi * k + sg * nu_al)
                    for k in (1, 2, 3) for sg in (-1, 1)) / (c2(nu_al, q) * sinc2(nu_al))
        return np.concatenate([np.log(c2(nu_in, q) * sinc2(nu_in)), 0.1 * alias])
    q = least_squares(res, [np.log(4.5), np.log(3.0), 0.7, np.log(4.0), 0.3]).x
    inband = c2(nu_in, q) * sinc2(nu_in)
    return {"ZOH_COMPENSATOR": [float(np.exp(q[0])), float(np.exp(q[1])), float(q[2]),
                                float(np.exp(q[3])), float(q[4])],
            "inband_max_error": float(np.abs(inband - 1).max())}


def figure(path, sigma, length, airspeed, rate, seeds, duration) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = 1.0 / rate
    fig, axes = plt.subplots(2, 1, figsize=(8.5, 7.5), sharex=True)
    f = np.geomspace(0.01, rate / 2, 3000)
    om = 2 * np.pi * f
    for ax, spectrum, models in ((axes[0], "von_karman", ("von_karman", "von_karman_campbell")),
                                 (axes[1], "dryden", ("dryden",))):
        exact = phi_w(spectrum, om, sigma, length, airspeed)
        for model, color in zip(models, ("C0", "C3")):
            gen = generator(model, sigma, length, airspeed, rate)
            cont = gen.spectrum(om) * gusts.zoh_factor(om, h) / exact
            samp = gen.sampled_spectrum(om, h) / exact
            ax.semilogx(f, cont, color=color, lw=1.8, label=f"{model}: w_g(t), exact (hold incl.)")
            ax.semilogx(f, samp, color=color, lw=1.0, ls="--",
                        label=f"{model}: samples w_g(k dt), exact (aliasing incl.)")
            # Welch average over seeds, in log bins (the estimator on real records)
            n = int(round(duration * rate))
            acc = None
            for seed in range(seeds):
                eta = gusts.noise_stream(seed).standard_normal(n) / np.sqrt(h)
                w = gusts.gust_velocity_samples(gen, eta, h)[int(rate * 5):]
                fw, pw = scipy.signal.welch(w, fs=rate, nperseg=2 ** 16)
                acc = pw if acc is None else acc + pw
            pw = acc / seeds
            edges = np.geomspace(0.1, rate / 2, 30)
            fc, rc = [], []
            for lo, hi in zip(edges[:-1], edges[1:]):
                sel = (fw >= lo) & (fw < hi)
                if sel.sum() < 2:
                    continue
                fc.append(np.sqrt(lo * hi))
                rc.append(np.trapezoid(pw[sel], fw[sel]) / np.trapezoid(
                    2 * np.pi * phi_w(spectrum, 2 * np.pi * fw[sel], sigma, length, airspeed),
                    fw[sel]))
            ax.semilogx(fc, rc, "o", color=color, ms=3.5,
                        label=f"{model}: Welch, {seeds} seeds x {duration:g} s")
        ax.axvspan(0.1, 0.4 * rate, color="0.93", zorder=0)
        ax.axhspan(0.95, 1.05, color="0.85", zorder=0)
        ax.axvline(117.0, color="0.4", lw=0.8, ls=":")
        ax.text(120.0, 0.08, "flutter\n~117 Hz", fontsize=8, color="0.3")
        ax.set_ylim(0.0, 1.3)
        ax.set_ylabel(f"PSD / exact {spectrum.replace('_', ' ')} " r"$\Phi_w$")
        ax.set_title(f"{spectrum.replace('_', ' ')}: U = {airspeed:g} m/s, L = {length:g} m, "
                     f"{rate:g} Hz samples (band 0.1 Hz .. 0.4 fs shaded, +-5 % band grey)",
                     fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
        ax.grid(True, which="both", lw=0.3)
    axes[1].set_xlabel("frequency [Hz]")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def print_table(out) -> None:
    """The results as a markdown table (docs/turbulence.md holds one)."""
    bands = out["bands_hz"]
    print(f"U = {out['airspeed_m_s']:g} m/s, L_w = {out['length_m']:g} m, sigma_w = "
          f"{out['sigma_m_s']:g} m/s, {out['rate_hz']:g} Hz; Welch: {out['seeds']} seeds x "
          f"{out['duration_s']:g} s")
    if "calibration" in out:
        print(f"calibration reference_s = {out['calibration']['reference_s']:.3f}")
    head = " | ".join(f"{a:g}-{b:g} Hz" for a, b in bands)
    print(f"| model | estimate | {head} | sigma / request |")
    print("|" + "---|" * (len(bands) + 3))
    for model, row in out["models"].items():
        ex = row["exact"]
        print(f"| {model} | exact, w_g(t) | " + " | ".join(f"{v:.3f}" for v in ex["continuous"])
              + " | |")
        print(f"| {model} | exact, samples | " + " | ".join(f"{v:.3f}" for v in ex["sampled"])
              + f" | {ex['sigma_samples_over_request']:.4f} |")
        if "welch" in row:
            w = row["welch"]
            print(f"| {model} | Welch mean (min..max) | " + " | ".join(
                f"{m:.3f} ({lo:.3f}..{hi:.3f})" for m, lo, hi in zip(w["mean"], w["min"], w["max"]))
                + f" | {w['sigma_mean']:.4f} ({w['sigma_min']:.4f}..{w['sigma_max']:.4f}) |")
    for model, row in out["models"].items():
        extra = ""
        if "sim_samples_per_s" in row:
            extra = (f", simulator {row['sim_samples_per_s']} samples/s "
                     f"(x reference_s: {row['sim_samples_per_s_x_reference_s']})")
        print(f"{model}: {row['exact']['states']} filter states, build {row['build_ms']:.2f} ms"
              + extra)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--airspeed", type=float, default=120.0)
    p.add_argument("--length", type=float, default=50.0)
    p.add_argument("--sigma", type=float, default=1.0)
    p.add_argument("--rate", type=float, default=2000.0)
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--duration", type=float, default=300.0)
    p.add_argument("--figure", metavar="PNG")
    p.add_argument("--fit-compensator", action="store_true")
    p.add_argument("--no-sim", action="store_true", help="skip the simulator speed")
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = p.parse_args(argv)
    if args.fit_compensator:
        print(json.dumps(fit_compensator(), indent=1))
        return 0
    edges = log_bands(0.1, 0.4 * args.rate)
    out = {"airspeed_m_s": args.airspeed, "length_m": args.length, "sigma_m_s": args.sigma,
           "rate_hz": args.rate, "bands_hz": [[round(a, 3), round(b, 3)] for a, b in
                                               zip(edges[:-1], edges[1:])],
           "seeds": args.seeds, "duration_s": args.duration, "models": {}}
    if not args.no_sim:
        from _calibration import calibration
        out["calibration"] = calibration()
    speeds = {} if args.no_sim else sim_speeds(MODELS, args.length, args.airspeed, args.rate)
    for model in MODELS:
        t0 = time.perf_counter()
        for _ in range(10):
            generator(model, args.sigma, args.length, args.airspeed, args.rate)
        row = {"build_ms": round(100 * (time.perf_counter() - t0), 3),
               "exact": exact_table(model, args.sigma, args.length, args.airspeed, args.rate,
                                    edges)}
        if args.seeds > 0:
            row["welch"] = welch_table(model, args.sigma, args.length, args.airspeed, args.rate,
                                       edges, args.seeds, args.duration)
        if not args.no_sim:
            sps = speeds[model]
            row["sim_samples_per_s"] = round(sps)
            row["sim_samples_per_s_x_reference_s"] = round(sps * out["calibration"]["reference_s"])
        out["models"][model] = row
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print_table(out)
    if args.figure:
        figure(args.figure, args.sigma, args.length, args.airspeed, args.rate,
               max(args.seeds, 1), args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
