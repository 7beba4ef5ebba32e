"""Calls into flutter_sim/aero/cache.py on the path of system.build_aeroelastic_model, cold and
warm, for the default config (fixed Mach) and ``aero.mach: matched``: the entries from outside the
module (by function) and the file reads and writes (load_arrays / save_arrays), with the time of
each build (inflated by the trace, so not a speed figure: bench/bench_aero.py is) and the number
of files the cache directory holds after it. Prints one JSON line per case.

Run: .venv/bin/python bench/trace_aero_cache.py
(works on any tree that has flutter_sim/aero/cache.py: PYTHONPATH=<tree> to compare trees)
"""

from __future__ import annotations

import collections
import json
import os
import sys
import tempfile
import time

CACHE_FILE = os.path.join("aero", "cache.py")


def traced(fn):
    """fn() under a profile hook counting calls into the cache module."""
    entries, io = collections.Counter(), collections.Counter()

    def hook(frame, event, arg):
        if event != "call" or not frame.f_code.co_filename.endswith(CACHE_FILE):
            return
        name = frame.f_code.co_name
        caller = frame.f_back
        if caller is None or not caller.f_code.co_filename.endswith(CACHE_FILE):
            entries[name] += 1
        if name in ("load_arrays", "save_arrays"):
            io[name] += 1

    sys.setprofile(hook)
    t0 = time.perf_counter()
    try:
        fn()
    finally:
        sys.setprofile(None)
    return time.perf_counter() - t0, dict(entries), dict(io)


def main() -> int:
    from flutter_sim import config
    from flutter_sim.system import build_aeroelastic_model

    for name, over in (("fixed_mach", {}), ("matched_mach", {"aero.mach": "matched"})):
        cfg = config.load_fin_config().replace(**over)
        with tempfile.TemporaryDirectory() as d:
            for phase in ("cold", "warm"):
                t, entries, io = traced(lambda: build_aeroelastic_model(cfg, "fm", cache_dir=d))
                print(json.dumps({"case": f"{name}/{phase}",
                                  "entries_from_outside": sum(entries.values()),
                                  "by_function": entries, "file_reads": io.get("load_arrays", 0),
                                  "file_writes": io.get("save_arrays", 0),
                                  "traced_build_s": round(t, 3), "files": len(os.listdir(d))}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
