"""On-disk cache of aero results, as npz files keyed by SHA-256: storage only.

This module knows files and keys, not what is in them: the owners of the data turn their
dataclasses into named arrays and back (``GeneralizedAerodynamicForces.to_arrays`` /
``from_arrays`` in aero/gaf.py, ``RogerFit`` in aero/rfa.py), and aero/chain.py strings the
chain together. So the arrows point one way: chain -> gaf, rfa -> cache -> config.

Location: ``cache_dir`` if given, else $FLUTTER_SIM_CACHE, else ~/.cache/flutter_sim/.
Keys hash everything a result depends on plus :func:`code_version` (a tag and a digest of the
source of every module the chain runs through, and the PanelAero version), so a changed config
or a changed code never reuses a stale entry. Every file stores its own key; a file that cannot
be read, lacks an array, or carries another key is treated as missing (and rebuilt), never
trusted. Writes go through a temporary file and an atomic rename.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

from flutter_sim import config

__all__ = ["CODE_TAG", "code_version", "cache_directory", "array_key", "config_key",
           "save_arrays", "load_arrays", "AERO_SECTIONS", "SOURCE_MODULES"]

#: bump by hand when the numbers change for reasons the sources below do not show
CODE_TAG = "flutter_sim.aero/2"

#: modules (relative to the flutter_sim package) whose source decides the chain's numbers
SOURCE_MODULES = ("aero/lattice.py", "aero/dlm.py", "aero/interpolation.py", "aero/gaf.py",
                  "aero/gust.py",
                  "aero/rfa.py", "aero/chain.py", "aero/mach.py", "structure/plate.py",
                  "structure/mesh.py", "structure/fin.py", "structure/modes.py")

#: config sections the structure + aero chain depends on (not sensors, damping)
AERO_SECTIONS = ("planform", "thickness", "material", "mesh", "support", "hinge",
                 "fictitious_mass", "aero", "rfa")


def source_digest(paths) -> str:
    """SHA-256 over the names and bytes of ``paths`` (a missing file counts as empty)."""
    h = hashlib.sha256()
    for p in paths:
        p = Path(p)
        h.update(p.name.encode() + b"\0")
        try:
            h.update(p.read_bytes())
        except OSError:
            pass
        h.update(b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """CODE_TAG | digest of SOURCE_MODULES | PanelAero version: part of every key."""
    root = Path(__file__).resolve().parents[1]
    try:
        panelaero = metadata.version("panelaero")
    except metadata.PackageNotFoundError:
        panelaero = "none"
    return f"{CODE_TAG}|{source_digest(root / m for m in SOURCE_MODULES)[:16]}|panelaero-{panelaero}"


def cache_directory(cache_dir=None) -> Path:
    """The cache directory (created on demand by the writers)."""
    if cache_dir is not None and cache_dir is not False:
        return Path(cache_dir)
    env = os.environ.get("FLUTTER_SIM_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "flutter_sim"


def array_key(kind: str, *arrays, extra=None) -> str:
    """SHA-256 of a kind tag, arrays (dtype, shape, bytes), plain extra data and code_version()."""
    h = hashlib.sha256()
    h.update(f"{code_version()}|{kind}".encode())
    for a in arrays:
        a = np.ascontiguousarray(np.asarray(a))
        h.update(f"|{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    h.update(json.dumps(extra, sort_keys=True, default=repr).encode())
    return h.hexdigest()


def config_key(cfg: config.FinConfig, basis_name: str, n_modes: int, **extra) -> str:
    """Key of the aero chain of a fin config: its structure, aero and rfa sections (every fit
    setting), the basis name, the number of modes, code_version() and any ``extra`` plain data
    (e.g. the Mach number of one table, the fit's fixed settings)."""
    sections = {name: getattr(cfg, name) for name in AERO_SECTIONS}
    if getattr(cfg, "structure", None) is not None:  # a deck or mode table: path and its sha256
        sections["structure"] = cfg.structure
    return config.config_digest(sections, {"basis": basis_name, "n_modes": int(n_modes),
                                           "code": code_version(), **extra})


def _path(kind: str, key: str, cache_dir) -> Path:
    return cache_directory(cache_dir) / f"{kind}-{key}.npz"


def save_arrays(kind: str, key: str, arrays: dict, cache_dir=None) -> Path:
    """Store named arrays under ``kind`` and ``key``; returns the file."""
    path = _path(kind, key, cache_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, cache_key=np.array(key), **{n: np.asarray(a) for n, a in arrays.items()})
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return path


def load_arrays(kind: str, key: str, names, cache_dir=None) -> dict | None:
    """The named arrays stored under ``kind`` and ``key``, or None when the file is missing,
    unreadable, lacks one of ``names`` or carries another key (such a file is removed)."""
    path = _path(kind, key, cache_dir)
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["cache_key"]) != key:
                raise ValueError("key mismatch")
            out = {n: np.array(data[n]) for n in names}
    except Exception:  # corrupt, truncated, foreign: drop it and rebuild
        try:
            path.unlink()
        except OSError:
            pass
        return None
    return out
