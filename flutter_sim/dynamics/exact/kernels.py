"""Compiled kernels of the modal path (numba, cached on disk beside this file): the loop runs
once per corner crossing and once per monitor window, on arrays of a few dozen entries, where
numpy call overhead would dominate. Plain arrays in, plain scalars out; regions stacked along
the first axis."""
from __future__ import annotations

import numpy as np
from numba import njit

from flutter_sim.dynamics.exact.roots import horner2, search


@njit(cache=True)
def _re_matvec(at_re, at_im, x, c, out):
    """out = c + Re(A x), A = (at_re + i at_im)^T (at_*: (len(x), len(out))), c (len(out),),
    summed from c in the order of x."""
    for k in range(out.shape[0]):
        out[k] = c[k]
    for j in range(x.shape[0]):
        xr, xi = x[j].real, x[j].imag
        for k in range(out.shape[0]):
            out[k] += at_re[j, k] * xr - at_im[j, k] * xi


@njit(cache=True)
def _interval_root(pk_re, pk_im, g, va, da, vb, db, corners, d2s, guard, cf, cf0, stack):
    """First corner crossing on one monitor interval: (s, corner row) with s in (0, 1] the
    fraction of the interval, or (NaN, -1). pk_re + i pk_im (n, K_t): the pitch Taylor rows of
    the interval; va, da, vb, db: pitch and pitch rate x dl at its ends; corners (c, 5): side,
    corner (relative to alpha_eq), tolerance, absolute corner, region step."""
    _re_matvec(pk_re, pk_im, g, cf0, cf)
    chord = 0.125 * d2s
    best_s = np.nan
    best_c = -1
    for c in range(corners.shape[0]):
        side, corner, tol = corners[c, 0], corners[c, 1], corners[c, 2]
        ga, gb = side * (va - corner), side * (vb - corner)
        dga, dgb = side * da, side * db
        sa = 0.0
        # on this corner (just crossed it); also a point that the switch's round-off left just
        # beyond it (up to 1e4 tol) while it moves in: the two regions' pitch can disagree by
        # 1e-13 rad there (a plant with many well-separated poles, e.g. the von Karman gust
        # filter), and an "already beyond" crossing at s = 0 would switch back, again and again
        # (issue 15); when chattering at round-off, any such point
        if abs(ga) <= tol or (ga < 0.0 and dga > 0.0 and -ga <= 1e4 * tol) or (
                guard and ga < 0.0 and dga > 0.0):
            ga = 0.0
            if guard:                            # chattering at round-off: step off it
                sa = 1e-9
                v, dv = horner2(cf, sa)
                ga, dga = side * (v - corner), side * dv
                if ga <= 0.0:
                    if best_c < 0 or sa < best_s:
                        best_s, best_c = sa, c
                    continue
            elif dga <= 0.0:                     # leaving at once: a crossing at s = 0
                if best_c < 0 or 0.0 < best_s:
                    best_s, best_c = 0.0, c
                continue
        elif ga < 0.0:                           # already beyond (round-off at a run start)
            if best_c < 0 or 0.0 < best_s:
                best_s, best_c = 0.0, c
            continue
        if best_c >= 0 and best_s <= sa:
            continue
        if ga > chord and gb > chord:            # this corner is out of reach
            continue
        s = search(cf, side, corner, d2s, sa, ga, dga, 1.0, gb, dgb, stack)
        if s == s and (best_c < 0 or s < best_s):
            best_s, best_c = s, c
    return best_s, best_c


@njit(cache=True)
def modal_events(t_s, r, g, mon, mon_ok, zero_run, next_t, t_end, m, dl,
                  lam, mon_re, mon_im, w2c, kind, lo, hi, tol_lo, tol_hi, eg, pk_re, pk_im,
                  corners, n_corners, tr_g, tr_gc, tr_m_re, tr_m_im, tr_mc,
                  seg_t, seg_r, seg_g, nseg, raw_t, raw_c, raw_rf, raw_rt, raw_z, nraw,
                  record, jump_t, jump_du, jump_w, ji):
    """The segment loop of the modal path, from time t_s in region r with coordinates g
    (modified in place) until a segment starts at or after next_t (status 0), the next
    crossing lies beyond t_end (1), the curvature bound is not finite (2), or the segment or
    crossing buffers are full (3). mon (2 (M+1),): the monitor values of g when mon_ok.
    Appends segments (start time, region, g) and, when record, crossings (time, absolute
    corner, region from, to, coordinates before the switch).

    Held inputs (zero-order hold): at the times jump_t[ji:] (ascending) the held input states
    jump by jump_du[k] (n_u,), i.e. g += W_r du with W_r = jump_w[r] (n, n_u) the held columns
    of V_r^-1. A monitor window never steps over a jump: the corner search is cut at the jump
    time, the segment ends there exactly and a new one starts with the new coordinates.
    Returns (status, t_s, r, mon_ok, zero_run, nseg, nraw, ji)."""
    n = g.shape[0]
    nm = mon.shape[0]
    dl2 = dl * dl
    cf = np.empty(pk_re.shape[3])
    cf0 = np.zeros(pk_re.shape[3])
    stack = np.empty((4 * 41 + 8, 8))
    z = np.empty(n, dtype=np.complex128)
    zero_m = np.zeros(nm)
    status = 0
    while True:
        if nseg >= seg_t.shape[0] or (record and nraw >= raw_t.shape[0]):
            status = 3
            break
        if not mon_ok:
            _re_matvec(mon_re[r], mon_im[r], g, zero_m, mon)
            mon_ok = True
        d2 = 0.0
        for j in range(n):
            d2 += abs(g[j]) * w2c[r, j]
        if not d2 < np.inf:
            status = 2
            break
        mu = 0.125 * d2 * dl2
        half = 0.5 * d2 * dl2
        kd, lo_r, hi_r = kind[r], lo[r], hi[r]
        q = 0                                      # first bad monitor point 1..M, 0 for none
        for k in range(1, m + 1):
            v = mon[2 * k]
            if ((kd == 0 and (v <= lo_r + mu or v >= hi_r - mu))
                    or (kd == 1 and v >= hi_r - mu) or (kd == 2 and v <= lo_r + mu)):
                q = k
                break
        v0 = mon[0]
        d0 = mon[1] * dl
        i0_ok = True
        if kd != 1:
            ga = v0 - lo_r
            if -tol_lo[r] <= ga <= tol_lo[r]:
                ga = 0.0
            if not ((ga > mu and q != 1) or (ga >= 0.0 and ga + d0 - half > 0.0)):
                i0_ok = False
        if kd != 2 and i0_ok:
            gb = hi_r - v0
            if -tol_hi[r] <= gb <= tol_hi[r]:
                gb = 0.0
            if not ((gb > mu and q != 1) or (gb >= 0.0 and gb - d0 - half > 0.0)):
                i0_ok = False
        if not i0_ok:
            i = 0
        elif q == 0:
            i = -1
        elif q == 1:
            i = 1 if m > 1 else -1
        else:
            i = q - 1
        s = np.nan
        c = -1
        # an input jump inside this window: no crossing is looked for beyond it
        cut = False
        rel = 0.0
        ij = 0
        if ji < jump_t.shape[0]:
            rel = (jump_t[ji] - t_s) / dl
            if rel <= m:
                ij = int(rel)
                if rel <= 1e-9 or i < 0 or i > ij or (i == ij and rel - ij <= 1e-12):
                    cut = True
        if i >= 0 and not cut:
            s, c = _interval_root(pk_re[r, i], pk_im[r, i], g, mon[2 * i], mon[2 * i + 1] * dl,
                                  mon[2 * i + 2], mon[2 * i + 3] * dl,
                                  corners[r, :n_corners[r]], d2 * dl2, zero_run >= 3, cf,
                                  cf0, stack)
            if ji < jump_t.shape[0] and rel <= m and i == ij and (c < 0 or s > rel - ij):
                c = -1
                cut = True
        if cut:
            tau = jump_t[ji] - t_s
            if tau < 0.0:
                tau = 0.0
            t_new = t_s + tau
            for j in range(n):
                g[j] = g[j] * np.exp(lam[r, j] * tau)
            wr = jump_w[r]
            du = jump_du[ji]
            for j in range(n):
                for q2 in range(du.shape[0]):
                    g[j] += wr[j, q2] * du[q2]
            ji += 1
            mon_ok = False
        elif c < 0:
            adv = m if i < 0 else i + 1
            t_new = t_s + adv * dl
            for j in range(n):
                g[j] = g[j] * eg[r, adv, j]
            mon_ok = False
        else:
            tau = (i + s) * dl
            t_new = t_s + tau
            if t_new > t_end:
                status = 1                         # the next crossing lies beyond this run
                break
            # a crossing within round-off of the last one (below the guard's 1e-9 dl step-off)
            zero_run = zero_run + 1 if tau <= 1e-10 * dl else 0
            for j in range(n):
                z[j] = g[j] * np.exp(lam[r, j] * tau)
            side = 0 if corners[r, c, 4] < 0.0 else 1
            r_new = r + int(corners[r, c, 4])
            # the new region's coordinates and monitor values in one pass over z
            tg = tr_g[r, side]
            for k in range(n):
                g[k] = tr_gc[r, side, k]
            for j in range(n):
                zj = z[j]
                for k in range(n):
                    g[k] += tg[j, k] * zj
            _re_matvec(tr_m_re[r, side], tr_m_im[r, side], z, tr_mc[r, side], mon)
            mon_ok = True
            if record:
                raw_t[nraw] = t_new
                raw_c[nraw] = corners[r, c, 3]
                raw_rf[nraw] = r
                raw_rt[nraw] = r_new
                raw_z[nraw] = z
                nraw += 1
            r = r_new
        t_s = t_new
        seg_t[nseg] = t_s
        seg_r[nseg] = r
        seg_g[nseg] = g
        nseg += 1
        if t_s >= next_t:
            break
    return status, t_s, r, mon_ok, zero_run, nseg, nraw, ji


@njit(cache=True)
def held_linear(g, eh, w, du, jump, out):
    """Modal coordinates of a linear law at the samples 1..n with held inputs: before step k
    (0-based) g += w du[k] when jump[k], then g *= e^{lam h} (eh). out (n, len(g)); entries
    below 1e-250 of the largest are zeroed (a decayed mode must not sink into subnormals)."""
    n = g.shape[0]
    for k in range(out.shape[0]):
        if jump[k]:
            for j in range(n):
                for q in range(du.shape[1]):
                    g[j] += w[j, q] * du[k, q]
        big = 0.0
        for j in range(n):
            g[j] = g[j] * eh[j]
            a = abs(g[j])
            if a > big:
                big = a
        for j in range(n):
            if abs(g[j]) < 1e-250 * big:
                g[j] = 0.0
            out[k, j] = g[j]

