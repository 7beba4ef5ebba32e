"""Modal path of the exact integrator (the default whenever it applies): eigenvector
coordinates per region, the segment list, sample reconstruction in blocks.

See the package docstring (flutter_sim.dynamics.exact) for the method."""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flutter_sim.dynamics.exact.kernels import held_linear, modal_events
from flutter_sim.dynamics.exact.results import Crossing, ExactRun
from flutter_sim.dynamics.exact.roots import TAYLOR_MAX_TERMS

_MAX_MODAL_COND = 1e6          # balanced eigenvector condition number accepted for the modal path
_MODAL_CHECK_TOL = 1e-12       # V e^{lam h} V^-1 vs expm(A h), relative, balanced coordinates
_CHUNK = 128                   # samples reconstructed (and checked against the bound) at a time
_NO_JUMP_STEPS = np.zeros(0, dtype=np.int64)
_NO_JUMP_DU = np.zeros((0, 1))


@dataclass
class _ModalRegion:
    """Region r in its eigenvector coordinates g: x = x_eq + Re(V g), g(t) = e^{lam t} g(0).

    mon rows (2 (M+1), n): pitch and pitch rate at the monitor points m dl, m = 0..M,
    interleaved (2m: pitch relative to alpha_eq, 2m + 1: rate), as (rows @ g).real. pkg[i] (K_t, n): Taylor coefficients of the
    pitch on [i dl, (i+1) dl] in s = (tau - i dl) / dl, highest power first. w2c: |alpha''|
    over the window is at most |g| @ w2c."""

    index: int
    lam: np.ndarray
    v: np.ndarray
    vt: np.ndarray
    vi: np.ndarray
    xe: np.ndarray
    lo: float                 # corners relative to alpha_eq (+-inf for none)
    hi: float
    lo_abs: float
    hi_abs: float
    tol_lo: float             # |distance| below which the state sits on that corner
    tol_hi: float
    kind: int                 # 0: two corners, 1: upper only, 2: lower only, 3: none
    mon: np.ndarray
    eg: np.ndarray
    pkg: np.ndarray
    w2c: np.ndarray
    trans: dict
    corners: tuple = ()       # (side, corner, tol, corner_abs, region step) of finite corners


@dataclass
class _Modal:
    regions: list
    m: int
    dl: float
    chunk_exp: np.ndarray | None      # single region: e^{lam j h}, j = 1..chunk
    chunk: int                        # samples per reconstruction (and flush) block
    packed: tuple = ()                # the regions stacked for _modal_events (see _pack)
    held_w: np.ndarray | None = None  # (n_regions, n, n_u): held columns of V_r^-1


def build_modal(ss, regions, dl: float, m: int, n_held: int = 0):
    """Eigendecomposition of every A_r (balanced); None when one is defective, ill-conditioned
    or singular with a forcing term, or does not reproduce expm(A_r h) (then the leaf path)."""
    a, b, p = ss.a, ss.hinge_input, ss.pitch_output
    n = a.shape[0]
    out = []
    radius = 0.0
    for idx, r in enumerate(regions):
        a_r = a - r.slope * np.outer(b, p)
        c_r = -r.intercept * b
        try:
            a_bal, (scale, _perm) = scipy.linalg.matrix_balance(a_r, permute=False,
                                                                separate=True)
            lam, vt = scipy.linalg.eig(a_bal)
        except (np.linalg.LinAlgError, ValueError):
            return None
        if not np.isfinite(lam).all():
            return None
        vt = vt / np.linalg.norm(vt, axis=0)
        cond = np.linalg.cond(vt)
        if not cond < _MAX_MODAL_COND:
            return None
        vti = np.linalg.inv(vt)
        hm = m * dl
        want = scipy.linalg.expm(a_bal * hm)
        got = ((vt * np.exp(lam * hm)) @ vti).real
        if not np.abs(got - want).max() <= _MODAL_CHECK_TOL * max(1.0, np.abs(want).max()):
            return None
        if np.any(c_r != 0.0):
            # the equilibrium with the held inputs at 0 (their rows of A_r are zero, so the
            # dynamic block alone is solved; the held inputs enter through g)
            nx = n - n_held
            xe = np.zeros(n)
            try:
                xe[:nx] = np.linalg.solve(a_r[:nx, :nx], -c_r[:nx])
            except np.linalg.LinAlgError:
                return None
            if not (np.isfinite(xe).all()
                    and np.abs(a_r @ xe + c_r).max() <= 1e-10 * np.abs(c_r).max()):
                return None
        else:
            xe = np.zeros(n)
        v = scale[:, None] * vt
        vi = vti / scale[None, :]
        radius = max(radius, float(np.abs(lam).max()) * dl)
        out.append(dict(index=idx, lam=lam, v=v, vi=vi, xe=xe, lo_abs=float(r.lower_rad),
                        hi_abs=float(r.upper_rad)))
    # Taylor terms on one monitor interval: |lam dl| <= rho, rho^k / k! below 1e-18
    kt = 1
    term = 1.0
    while term > 1e-18 and kt < TAYLOR_MAX_TERMS:
        term *= radius / kt
        kt += 1
    kk = np.arange(kt)[::-1]
    fact = np.array([math.factorial(int(k)) for k in kk], dtype=float)
    mod = []
    for d in out:
        lam, v = d["lam"], d["v"]
        cp = p @ v                                     # alpha - alpha_eq = Re(cp . g)
        eg = np.exp(np.outer(np.arange(m + 1) * dl, lam))
        mon = np.empty((2 * (m + 1), lam.size), dtype=complex)
        mon[0::2] = eg * cp
        mon[1::2] = eg * (cp * lam)
        pk = (np.power.outer(lam * dl, kk) / fact).T * cp       # (K_t, n)
        pkg = pk[None, :, :] * eg[:m, None, :]
        w2c = np.abs(cp) * np.abs(lam) ** 2 * np.maximum(1.0, np.exp(lam.real * m * dl))
        ae = float(p @ d["xe"])
        lo_abs, hi_abs = d["lo_abs"], d["hi_abs"]
        kind = (0 if math.isfinite(lo_abs) and math.isfinite(hi_abs) else
                1 if math.isfinite(hi_abs) else 2 if math.isfinite(lo_abs) else 3)
        v = _flush(v, 1e-60)
        mod.append(_ModalRegion(
            index=d["index"], lam=lam, v=v, vt=np.ascontiguousarray(v.T),
            vi=_flush(d["vi"], 1e-60), xe=d["xe"], lo=lo_abs - ae, hi=hi_abs - ae, lo_abs=lo_abs, hi_abs=hi_abs,
            tol_lo=1e-12 * abs(lo_abs) if math.isfinite(lo_abs) else 0.0,
            tol_hi=1e-12 * abs(hi_abs) if math.isfinite(hi_abs) else 0.0,
            kind=kind, mon=np.ascontiguousarray(_flush(mon, 1e-60)), eg=_flush(eg, 1e-60),
            pkg=np.ascontiguousarray(_flush(pkg, 1e-60)),
            w2c=w2c, trans={}))
    for i, reg in enumerate(mod):
        reg.corners = tuple(c for c in ((1.0, reg.lo, reg.tol_lo, reg.lo_abs, -1),
                                        (-1.0, reg.hi, reg.tol_hi, reg.hi_abs, +1))
                            if math.isfinite(c[1]))
        for j in (i - 1, i + 1):
            if 0 <= j < len(mod):
                other = mod[j]
                dxe = other.vi @ (reg.xe - other.xe)
                # one product gives the new coordinates and the new region's monitor rows
                big = np.concatenate([other.vi, other.mon @ other.vi]) @ reg.v
                reg.trans[j] = (np.ascontiguousarray(_flush(big, 1e-60)),
                                np.concatenate([dxe, other.mon @ dxe]))
    # a chunk may not let a mode decay by more than 1e-60 before its coordinates are flushed
    h = m * dl / 2.0
    decay = max(float(-d["lam"].real.min()) for d in out)
    chunk = int(max(4, min(_CHUNK, math.floor(138.0 / max(decay * h, 1e-300)))))
    chunk_exp = None
    if len(mod) == 1:
        chunk_exp = np.exp(np.outer(h * np.arange(1, chunk + 1), mod[0].lam))
        chunk_exp = np.where(np.abs(chunk_exp) < 1e-60, 0.0, chunk_exp)
    return _Modal(regions=mod, m=m, dl=dl, chunk_exp=chunk_exp, chunk=chunk,
                  packed=_pack(mod, m) if len(mod) > 1 else (),
                  held_w=np.ascontiguousarray(
                      np.array([reg.vi[:, n - n_held:] for reg in mod], dtype=np.complex128)))


def _flush(z, rel=1e-40):
    """Zero the entries below rel times the largest magnitude: fast-decaying modes (and
    eigenvector entries at round-off) would otherwise sink into subnormal numbers, whose
    arithmetic is orders of magnitude slower; they weigh nothing at that level."""
    mag = np.abs(z)
    return np.where(mag < rel * mag.max(), 0.0, z)


def _pack(mod, m):
    """The regions' modal data stacked into plain arrays for _modal_events (argument order)."""
    nr, n = len(mod), mod[0].lam.size
    nm = 2 * (m + 1)
    kt = mod[0].pkg.shape[1]
    corners = np.zeros((nr, 2, 5))
    n_corners = np.zeros(nr, dtype=np.int64)
    tr_g = np.zeros((nr, 2, n, n), dtype=np.complex128)
    tr_gc = np.zeros((nr, 2, n), dtype=np.complex128)
    tr_m = np.zeros((nr, 2, nm, n), dtype=np.complex128)
    tr_mc = np.zeros((nr, 2, nm))
    for i, reg in enumerate(mod):
        n_corners[i] = len(reg.corners)
        for c, row in enumerate(reg.corners):
            corners[i, c] = row
        for j, (big, const) in reg.trans.items():
            side = 0 if j < i else 1
            tr_g[i, side], tr_gc[i, side] = big[:n], const[:n]
            tr_m[i, side], tr_mc[i, side] = big[n:], const[n:].real
    cont = np.ascontiguousarray
    mon = np.array([reg.mon for reg in mod])
    pkg = np.array([reg.pkg for reg in mod]).reshape(nr, m, kt, n)
    # matrices transposed (input index first): the kernels' inner loops then run over
    # contiguous outputs, which vectorise without reordering any sum
    mon = mon.transpose(0, 2, 1)
    pkg = pkg.transpose(0, 1, 3, 2)
    tr_g = tr_g.transpose(0, 1, 3, 2)
    tr_m = tr_m.transpose(0, 1, 3, 2)
    return (cont(np.array([reg.lam for reg in mod], dtype=np.complex128)),
            cont(mon.real), cont(mon.imag),
            cont(np.array([reg.w2c for reg in mod], dtype=float)),
            np.array([reg.kind for reg in mod], dtype=np.int64),
            np.array([reg.lo for reg in mod], dtype=float),
            np.array([reg.hi for reg in mod], dtype=float),
            np.array([reg.tol_lo for reg in mod], dtype=float),
            np.array([reg.tol_hi for reg in mod], dtype=float),
            cont(np.array([reg.eg for reg in mod], dtype=np.complex128)),
            cont(pkg.real), cont(pkg.imag), corners, n_corners,
            cont(tr_g), tr_gc, cont(tr_m.real), cont(tr_m.imag), tr_mc)



def _small_matmul(z, mat):
    """z @ mat in row blocks small enough that BLAS stays on one thread: on a loaded machine
    a threaded product of this size costs milliseconds instead of microseconds."""
    rows = max(1, 40000 // (mat.shape[0] * mat.shape[1]))
    if z.shape[0] <= rows:
        return z @ mat
    out = np.empty((z.shape[0], mat.shape[1]), dtype=np.result_type(z, mat))
    for i in range(0, z.shape[0], rows):
        np.matmul(z[i:i + rows], mat, out=out[i:i + rows])
    return out


def _reconstruct(regs, seg_t, seg_r, seg_g, k0, k1, h, out):
    """States at the sample times (k0+1..k1) h from the segments (arrays: start times
    ascending, regions, coordinates)."""
    tk = h * np.arange(k0 + 1, k1 + 1)
    idx = np.searchsorted(seg_t, tk, side="right") - 1
    dt = tk - seg_t[idx]
    rr = seg_r[idx]
    present = np.unique(rr).tolist()
    if len(present) == 1:
        reg = regs[present[0]]
        z = seg_g[idx] * np.exp(np.multiply.outer(dt, reg.lam))
        out[k0:k1] = _small_matmul(z, reg.vt).real + reg.xe
        return rr
    for r in present:
        sel = np.flatnonzero(rr == r)
        reg = regs[r]
        z = seg_g[idx[sel]] * np.exp(np.multiply.outer(dt[sel], reg.lam))
        out[k0 + sel] = _small_matmul(z, reg.vt).real + reg.xe
    return rr


def _first_bad(out, k0, k1, p, bound):
    """Index (relative to k0) of the first sample beyond the bound or not finite, or -1."""
    blk = out[k0:k1]
    ok = np.abs(blk @ p) <= bound
    ok &= np.isfinite(blk).all(axis=1)
    if ok.all():
        return -1
    return int(np.argmin(ok))


_SPARE = threading.local()   # per thread: the segment buffers of the last run without record


def _buffers(n, cap, record):
    """Buffers for one run: a fresh set when crossings are recorded (they are read after the
    run), else the calling thread's spare set of this width, reused (each run starts it at
    segment 0). Allocating ~0.1 MB a call was 2-3 % of a real-time node's loop (page faults
    of a fresh mapping); per thread, since twins may integrate in other threads."""
    if record:
        return _Buffers(n, cap, record)
    spare = getattr(_SPARE, "bufs", None)
    if spare is None:
        spare = _SPARE.bufs = {}
    buf = spare.get(n)
    if buf is None or buf.seg_t.shape[0] < cap:
        buf = spare[n] = _Buffers(n, cap, False)
    return buf


class _Buffers:
    """Growable segment and crossing buffers handed to _modal_events."""

    def __init__(self, n, cap, record):
        self.seg_t = np.empty(cap)
        self.seg_r = np.empty(cap, dtype=np.int64)
        self.seg_g = np.empty((cap, n), dtype=np.complex128)
        rcap = cap if record else 1
        self.raw_t = np.empty(rcap)
        self.raw_c = np.empty(rcap)
        self.raw_rf = np.empty(rcap, dtype=np.int64)
        self.raw_rt = np.empty(rcap, dtype=np.int64)
        self.raw_z = np.empty((rcap, n), dtype=np.complex128)

    def grow_segments(self):
        cap = 2 * self.seg_t.shape[0]
        for name in ("seg_t", "seg_r", "seg_g"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[:old.shape[0]] = old
            setattr(self, name, new)

    def grow_raw(self):
        cap = 2 * self.raw_t.shape[0]
        for name in ("raw_t", "raw_c", "raw_rf", "raw_rt", "raw_z"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[:old.shape[0]] = old
            setattr(self, name, new)


def run_modal(integ, x0, n_steps, bound, r, record, jumps=None):
    """The modal path of ExactIntegrator.run (see the module docstring). jumps: None, or
    (steps (n_j,) ascending in 1..n_steps-1, du (n_j, n_u)): the held inputs jump by du at the
    start of those steps (at t = step h)."""
    md = integ._modal
    regs = md.regions
    n, h, dl, m, chunk = integ.n, integ.h, md.dl, md.m, md.chunk
    p = integ.p
    out = np.empty((n_steps, n))
    reg = regs[r]
    g = _flush(reg.vi @ (x0 - reg.xe))
    diverged = False
    done = 0
    if jumps is not None:
        jump_steps, jump_du = jumps
    else:
        jump_steps, jump_du = _NO_JUMP_STEPS, _NO_JUMP_DU
    if len(regs) == 1 and jump_steps.size:      # linear law with held inputs: one recursion
        jump = np.zeros(n_steps, dtype=np.bool_)
        du = np.zeros((n_steps, jump_du.shape[1]))
        jump[jump_steps] = True
        du[jump_steps] = jump_du
        z = np.empty((n_steps, n), dtype=np.complex128)
        held_linear(np.ascontiguousarray(g, dtype=np.complex128), md.chunk_exp[0],
                    md.held_w[0], du, jump, z)
        for k0 in range(0, n_steps, chunk):
            k1 = min(k0 + chunk, n_steps)
            out[k0:k1] = _small_matmul(z[k0:k1], reg.vt).real + reg.xe
            bad = _first_bad(out, k0, k1, integ.pb, bound)
            if bad >= 0:
                return ExactRun(states=out[:k0 + bad], region=0, diverged=True, crossings=[])
        return ExactRun(states=out, region=0, diverged=False, crossings=[])
    if len(regs) == 1:                           # linear law: whole chunks, no corners
        ce = md.chunk_exp
        while done < n_steps:
            k1 = min(done + chunk, n_steps)
            z = ce[:k1 - done] * g
            out[done:k1] = _small_matmul(z, reg.vt).real + reg.xe
            bad = _first_bad(out, done, k1, integ.pb, bound)
            if bad >= 0:
                done += bad
                diverged = True
                break
            g = _flush(z[-1])
            done = k1
        return ExactRun(states=out[:done], region=0, diverged=diverged, crossings=[])
    pk = md.packed
    t_end = n_steps * h
    g = np.ascontiguousarray(g, dtype=np.complex128)
    buf = _buffers(n, 4 * chunk + 64, record)
    buf.seg_t[0], buf.seg_r[0], buf.seg_g[0] = 0.0, r, g
    nseg, nraw = 1, 0
    t_s = 0.0
    zero_run = 0
    dead = False
    regions_out = None
    mon = np.empty(2 * (m + 1))
    mon_ok = False
    jump_t = h * jump_steps.astype(float)          # the same products as the sample times
    jump_du = np.ascontiguousarray(jump_du, dtype=float)
    ji = 0
    next_t = min(done + chunk, n_steps) * h        # time of the next block's last sample
    while done < n_steps:
        status, t_s, r, mon_ok, zero_run, nseg, nraw, ji = modal_events(
            t_s, r, g, mon, mon_ok, zero_run, next_t, t_end, m, dl, *pk,
            buf.seg_t, buf.seg_r, buf.seg_g, nseg, buf.raw_t, buf.raw_c, buf.raw_rf,
            buf.raw_rt, buf.raw_z, nraw, record, jump_t, jump_du, md.held_w, ji)
        if status == 3:                            # a buffer is full: grow it, go on
            if nseg >= buf.seg_t.shape[0]:
                buf.grow_segments()
            if record and nraw >= buf.raw_t.shape[0]:
                buf.grow_raw()
            continue
        if status == 1:
            break                                  # the next crossing lies beyond this run
        if status == 2:
            dead = True
            break
        reg = regs[r]
        while done < n_steps:
            k1 = min(done + chunk, n_steps)
            if k1 * h > t_s:
                break
            rr = _reconstruct(regs, buf.seg_t[:nseg], buf.seg_r[:nseg], buf.seg_g[:nseg],
                              done, k1, h, out)
            bad_i = _first_bad(out, done, k1, integ.pb, bound)
            if bad_i >= 0:
                regions_out = int(rr[bad_i - 1]) if bad_i > 0 else None
                done += bad_i
                diverged = True
                break
            done = k1
            keep = int(np.searchsorted(buf.seg_t[:nseg], k1 * h, side="right")) - 1
            if keep > 0:
                nseg -= keep
                buf.seg_t[:nseg] = buf.seg_t[keep:keep + nseg]
                buf.seg_r[:nseg] = buf.seg_r[keep:keep + nseg]
                buf.seg_g[:nseg] = buf.seg_g[keep:keep + nseg]
            # project onto real states (Im(V g) = 0): round-off leaves an imaginary part that
            # an unstable region amplifies; it never reaches Re(V g), but it inflates the
            # curvature bound. Zero the decayed modes at the same time.
            g[:] = _flush(reg.vi @ (reg.v @ g).real)
            buf.seg_g[nseg - 1] = g
        next_t = min(done + chunk, n_steps) * h
        if diverged:
            break
    if not diverged and done < n_steps:
        # the rest lies in the current segment (or the run stopped on a non-finite state)
        k1 = n_steps
        if dead:
            k1 = min(n_steps, int(math.floor(t_s / h)))
        if k1 > done:
            rr = _reconstruct(regs, buf.seg_t[:nseg], buf.seg_r[:nseg], buf.seg_g[:nseg],
                              done, k1, h, out)
            bad_i = _first_bad(out, done, k1, integ.pb, bound)
            if bad_i >= 0:
                regions_out = int(rr[bad_i - 1]) if bad_i > 0 else None
                k1 = done + bad_i
                diverged = True
        done = k1
        if dead:
            diverged = True
    region = r if not diverged else (regions_out if regions_out is not None else r)
    crossings = []
    if record and nraw:
        t_last = done * h
        # the pitch of each located state x = x_eq + Re(V z), batched per region
        zs = buf.raw_z[:nraw]
        rf = buf.raw_rf[:nraw]
        alphas = np.empty(nraw)
        for k in np.unique(rf).tolist():
            sel = np.flatnonzero(rf == k)
            rg = regs[k]
            xs = _small_matmul(zs[sel], rg.vt).real + rg.xe
            alphas[sel] = np.einsum("ij,j->i", xs, p)
        # step index and time into the step of each crossing, as one array operation
        t = buf.raw_t[:nraw]
        keep = nraw
        if diverged:
            late = t > t_last + h
            if late.any():
                keep = int(np.argmax(late))
        t = t[:keep]
        step = np.minimum((t / h).astype(np.int64), max(n_steps - 1, 0))
        tau = t - step * h
        neg = tau < 0.0
        step[neg] -= 1
        tau[neg] = t[neg] - step[neg] * h
        tau = np.minimum(np.maximum(tau, 0.0), h)
        crossings = [Crossing(step=k, tau_s=ta, boundary_rad=c, alpha_rad=a, region_from=f,
                              region_to=to)
                     for k, ta, c, a, f, to in zip(step.tolist(), tau.tolist(),
                                                   buf.raw_c[:keep].tolist(),
                                                   alphas[:keep].tolist(), rf[:keep].tolist(),
                                                   buf.raw_rt[:keep].tolist())]
    return ExactRun(states=out[:done], region=region, diverged=diverged, crossings=crossings)

