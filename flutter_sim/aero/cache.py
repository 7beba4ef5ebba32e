"""The on-disk memo of the aero chain: one decorator over an npz store keyed by SHA-256.

This module knows files, keys and calls, not what is in them: a memoised function's result type
turns itself into named arrays and back (``to_arrays`` / ``from_arrays``, e.g.
``chain.AeroChain``), and the caller says which arguments the key hashes. So the arrows point one
way: system -> chain -> gaf, rfa; system -> cache (numpy only): this module imports no aero module.

:func:`memoised` is the boundary (flutter_sim/system/ wraps ``chain.aero_chain`` in it once):

* key: SHA-256 of the kind, the function's name, every argument not in ``ignore`` (numpy
  arrays by dtype, shape and bytes; dataclasses by class and fields; plain data as JSON with
  exact float repr) and :func:`code_version`;
* location: ``cache_dir`` if given, else $FLUTTER_SIM_CACHE, else ~/.cache/flutter_sim/;
  ``cache_dir=False`` calls the function and neither reads nor writes;
* one read per call: a hit opens one file ``<kind>-<key>.npz``; a miss computes and writes it;
* every file stores its key; a file that cannot be read, lacks an array, carries another key,
  decodes to None or fails the ``check`` is treated as missing (and replaced), never trusted;
* writes go to a temporary file in the same directory and an atomic rename: processes that
  miss at once (nodes starting together, sweep workers) each compute and the last rename
  wins, with identical bytes; a reader never sees a partial file. No pickle is ever loaded.
  A directory that cannot be written (read-only, full) costs the entry, not the result: the
  call logs a warning and returns what it computed.

(joblib.Memory was measured against this: its import adds 0.11-0.14 s to a start whose warm
model takes 0.02-0.06 s, it digests only the decorated function's own source and wipes the
function's whole cache when that differs (two installs sharing ~/.cache would wipe each
other), and it stores pickles; docs/aero-cache.md.)
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import json
import logging
import os
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

_log = logging.getLogger(__name__)

__all__ = ["CODE_TAG", "SOURCE_MODULES", "code_version", "source_digest", "cache_directory",
           "input_key", "memoised", "save_arrays", "load_arrays"]

#: bump by hand when the numbers change for reasons the sources below do not show
CODE_TAG = "flutter_sim.aero/3"

#: modules (relative to the flutter_sim package) whose source decides the chain's numbers: the
#: aero steps, and the structure that makes the FinModel and ModalBasis the key identifies by
#: their config sections (a new structure source adds its modules here)
SOURCE_MODULES = ("aero/lattice.py", "aero/dlm.py", "aero/interpolation.py", "aero/gaf.py",
                  "aero/gust.py", "aero/rfa.py", "aero/chain.py", "aero/mach.py",
                  "structure/plate.py", "structure/mesh.py", "structure/fin.py",
                  "structure/modes.py", "structure/source.py", "structure/bdf.py",
                  "structure/imported_modes.py", "structure/nastran.py")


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


def _plain(obj):
    """JSON-able canonical form: arrays by dtype, shape and SHA-256 of their bytes."""
    if isinstance(obj, np.ndarray) or isinstance(obj, np.generic):
        a = np.ascontiguousarray(obj)
        return {"ndarray": a.dtype.str, "shape": list(a.shape),
                "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"dataclass": type(obj).__qualname__,
                **{f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cache key: cannot hash a {type(obj).__name__} ({obj!r:.60}); pass plain "
                    "data, arrays or dataclasses, or name the argument in ignore")


def input_key(kind: str, inputs) -> str:
    """SHA-256 of a kind tag, plain ``inputs`` (see :func:`memoised`) and code_version()."""
    payload = json.dumps([code_version(), kind, _plain(inputs)], sort_keys=True,
                         separators=(",", ":"))
    return hashlib.sha256(payload.encode()).hexdigest()


def memoised(kind: str, result, ignore=(), check=None):
    """Decorator: memoise ``fn`` on disk as ``<kind>-<key>.npz`` (see the module docstring).

    result: the result type, with ``to_arrays() -> dict`` and ``from_arrays(dict) -> obj | None``.
    ignore: argument names the key does not hash (objects another argument identifies).
    check: ``check(obj, **arguments) -> bool``, a hit that fails it is recomputed.
    The wrapper takes one more keyword, ``cache_dir`` (None | path | False), and has
    ``.key(*args, **kwargs)``, the key a call would use.
    """
    def decorate(fn):
        signature = inspect.signature(fn)
        name = f"{fn.__module__}.{fn.__qualname__}"

        def arguments(args, kwargs) -> dict:
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            return bound.arguments

        def key_of(bound: dict) -> str:
            return input_key(kind, [name, {n: v for n, v in bound.items() if n not in ignore}])

        @functools.wraps(fn)
        def memoised_call(*args, cache_dir=None, **kwargs):
            if cache_dir is False:
                return fn(*args, **kwargs)
            bound = arguments(args, kwargs)
            key = key_of(bound)
            stored = load_arrays(kind, key, None, cache_dir)
            try:
                hit = None if stored is None else result.from_arrays(stored)
            except (KeyError, ValueError, TypeError, IndexError):  # another layout: rebuild
                hit = None
            if hit is not None and (check is None or check(hit, **bound)):
                return hit
            out = fn(*args, **kwargs)
            try:
                save_arrays(kind, key, out.to_arrays(), cache_dir)
            except OSError as exc:
                _log.warning("aero cache: cannot store %s in %s (%s); computing it again at the "
                             "next start", kind, cache_directory(cache_dir), exc)
            return out

        memoised_call.key = lambda *args, **kwargs: key_of(arguments(args, kwargs))
        return memoised_call
    return decorate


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


def load_arrays(kind: str, key: str, names=None, cache_dir=None) -> dict | None:
    """The arrays stored under ``kind`` and ``key`` (all of them, or the ``names``), or None when
    the file is missing, unreadable, lacks one of ``names`` or carries another key (such a file
    is removed)."""
    path = _path(kind, key, cache_dir)
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["cache_key"]) != key:
                raise ValueError("key mismatch")
            out = {n: np.array(data[n]) for n in (data.files if names is None else names)
                   if n != "cache_key"}
    except FileNotFoundError:
        return None
    except Exception:  # corrupt, truncated, foreign: drop it and rebuild
        try:
            path.unlink()
        except OSError:
            pass
        return None
    return out
