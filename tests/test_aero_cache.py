"""The aero chain's disk memo: one boundary (system.aero_model around chain.aero_chain) that reads
one file per call when warm, and never reuses a result for a changed config or code.

What is checked against what: the results are compared bit for bit with a build that bypasses
the cache (cache_dir=False); reads and writes are counted by wrapping aero/cache.py's two file
functions (they still read and write the real npz files); concurrency with real processes.
"""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flutter_sim import config, system
from flutter_sim.aero import cache, chain

#: one change per section the chain depends on (the tip moved 8 mm forward keeps the sensors on it)
CHANGES = (
    {"hinge.k_alpha_nm_per_rad": 100.0}, {"material.youngs_modulus_pa": 70e9},
    {"thickness.root_m": 0.004}, {"fictitious_mass.factor": 1000.0},
    {"planform.tip_leading_edge_x_m": 0.070, "planform.tip_chord_m": 0.086},
    {"mesh.spanwise_elements": 5}, {"support.kind": "segment"}, {"aero.chordwise_boxes": 8},
    {"aero.kernel": "quartic"}, {"aero.mach": 0.3}, {"aero.reflection_plane": False},
    {"rfa.lag_count": 3}, {"rfa.k_max": 1.2}, {"rfa.lag_bounds": [0.05, 2.0]},
    {"rfa.match_steady": False}, {"rfa.min_lag_ratio": 1.4})


@pytest.fixture
def io(monkeypatch):
    """Counts of the cache's file reads and writes (the real functions do the work)."""
    counts = {"read": 0, "write": 0}
    load, save = cache.load_arrays, cache.save_arrays

    def counted_load(*a, **kw):
        counts["read"] += 1
        return load(*a, **kw)

    def counted_save(*a, **kw):
        counts["write"] += 1
        return save(*a, **kw)

    monkeypatch.setattr(cache, "load_arrays", counted_load)
    monkeypatch.setattr(cache, "save_arrays", counted_save)

    def take():
        out = dict(counts)
        counts.update(read=0, write=0)
        return out
    return take


def key(cfg, basis="fm", n=6):
    fin, modes, structure = system.structure_model(cfg, basis, n)
    return system.aero_model.key(structure, cfg.aero, cfg.rfa, chain.FIXED_FIT_SETTINGS, fin, modes)


def arrays(model) -> dict:
    out = {f"gaf.{n}": v for n, v in model.gaf.to_arrays().items()}
    out.update({f"rfa.{n}": v for n, v in model.rfa.to_arrays().items()})
    out.update({f"rfg.{n}": v for n, v in model.gust_rfa.to_arrays().items()})
    if model.mach_table is not None:
        out.update({f"table.{n}": v for n, v in model.mach_table.to_arrays().items()})
    return out


def assert_bitwise_equal(a, b):
    x, y = arrays(a), arrays(b)
    assert sorted(x) == sorted(y)
    for n in x:
        assert x[n].dtype == y[n].dtype and x[n].tobytes() == y[n].tobytes(), n


def test_warm_build_reads_one_file_per_boundary_call(tmp_path, io):
    cfg = config.load_fin_config()
    cold = system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
    assert io() == {"read": 1, "write": 1}  # the miss looks once, then stores once
    assert [p.name.split("-")[0] for p in tmp_path.iterdir()] == ["aero"]
    warm = system.build_aeroelastic_model(config.load_fin_config(), "fm", cache_dir=tmp_path)
    assert io() == {"read": 1, "write": 0}
    assert_bitwise_equal(warm, cold)
    assert_bitwise_equal(warm, system.build_aeroelastic_model(cfg, "fm", cache_dir=False))
    assert io() == {"read": 0, "write": 0}  # cache_dir=False neither reads nor writes
    assert len(list(tmp_path.iterdir())) == 1


def test_matched_mach_tables_are_one_entry_too(tmp_path, io):
    cfg = config.load_fin_config().replace(**{"aero.mach": "matched"})
    cold = system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
    assert io() == {"read": 1, "write": 1}
    warm = system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
    assert io() == {"read": 1, "write": 0}
    assert_bitwise_equal(warm, cold)
    assert len(warm.mach_table.gafs) == len(cfg.aero.mach_table) and warm.mach == 0.0
    np.testing.assert_array_equal(warm.at_mach(0.33).rfa.coefficients,
                                  cold.at_mach(0.33).rfa.coefficients)


def test_changed_config_key_or_code_digest_misses(tmp_path, io, monkeypatch):
    cfg = config.load_fin_config()
    k0 = key(cfg)
    # every structure, aero and rfa setting moves the key, as do the basis and N; the node's
    # damping and sensors do not enter the chain
    for change in CHANGES:
        assert key(cfg.replace(**change)) != k0, change
    assert key(cfg, "direct") != k0 and key(cfg, "fm", 5) != k0
    assert key(cfg.replace(**{"damping.modal_damping_ratio": 0.01})) == k0
    assert key(cfg.replace(**{"sensors.leading_edge.x_m": 0.1})) == k0
    with monkeypatch.context() as m:
        m.setitem(chain.FIXED_FIT_SETTINGS, "max_iterations", 10)
        assert key(cfg) != k0

    system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
    io()
    three = system.build_aeroelastic_model(cfg.replace(**{"rfa.lag_count": 3}), "fm",
                                           cache_dir=tmp_path)
    assert io() == {"read": 1, "write": 1} and three.rfa.lag_count == 3
    # the same config under another code version: a miss, a new entry
    monkeypatch.setattr(cache, "code_version", lambda: "flutter_sim.aero/test|other|panelaero-x")
    assert key(cfg) != k0
    system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
    assert io()["write"] == 1
    assert len(list(tmp_path.glob("aero-*.npz"))) == 3


def test_corrupt_or_foreign_files_are_rebuilt_not_trusted(tmp_path, io):
    cfg = config.load_fin_config()
    first = system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
    (entry,) = tmp_path.glob("aero-*.npz")
    good = entry.read_bytes()
    for bad in (b"not an npz file", good[: len(good) // 2]):
        entry.write_bytes(bad)
        io()
        again = system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path)
        assert io() == {"read": 1, "write": 1}
        assert_bitwise_equal(again, first)
    # a sound file stored under another key is not served for this one
    other = cache.save_arrays("aero", "0" * 64, {"x": np.zeros(2)}, tmp_path)
    entry.write_bytes(other.read_bytes())
    io()
    assert_bitwise_equal(system.build_aeroelastic_model(cfg, "fm", cache_dir=tmp_path), first)
    assert io() == {"read": 1, "write": 1}
    assert not list(tmp_path.glob("*.tmp"))


def test_an_unwritable_directory_costs_the_entry_not_the_model(tmp_path, caplog):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    cfg = config.load_fin_config()
    with caplog.at_level("WARNING", logger="flutter_sim.aero.cache"):
        model = system.build_aeroelastic_model(cfg, "fm", cache_dir=blocker / "aero")
    assert "cannot store aero" in caplog.text
    assert_bitwise_equal(model, system.build_aeroelastic_model(cfg, "fm", cache_dir=False))


def test_a_stored_chain_is_used_only_on_its_mode_shapes(tmp_path, io):
    """A structure source whose key forgot an input gets a recomputation, not a stale chain."""
    cfg = config.load_fin_config()
    fin, fm, structure = system.structure_model(cfg, "fm", 6)
    _, direct, _ = system.structure_model(cfg, "direct", 6)
    args = (structure, cfg.aero, cfg.rfa, chain.FIXED_FIT_SETTINGS)
    a = system.aero_model(*args, fin=fin, basis=fm, cache_dir=tmp_path)
    b = system.aero_model(*args, fin=fin, basis=direct, cache_dir=tmp_path)  # same key
    assert io() == {"read": 2, "write": 2}
    np.testing.assert_array_equal(b.shapes_full, direct.shapes_full)
    assert np.abs(b.gaf.matrices - a.gaf.matrices).max() > 1e-3 * np.abs(a.gaf.matrices).max()


def test_cache_location_rules(tmp_path, monkeypatch, io):
    monkeypatch.setenv("FLUTTER_SIM_CACHE", str(tmp_path / "env"))
    assert cache.cache_directory() == tmp_path / "env"
    assert cache.cache_directory(tmp_path / "given") == tmp_path / "given"
    monkeypatch.delenv("FLUTTER_SIM_CACHE")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.cache_directory() == tmp_path / "home" / ".cache" / "flutter_sim"
    assert cache.cache_directory(False) == cache.cache_directory(None)
    monkeypatch.setenv("FLUTTER_SIM_CACHE", str(tmp_path / "env"))
    cfg = config.load_fin_config()
    system.build_aeroelastic_model(cfg, "fm")  # None: the environment's directory
    assert len(list((tmp_path / "env").glob("aero-*.npz"))) == 1
    assert not (tmp_path / "home").exists()


def test_code_version_follows_the_source(tmp_path):
    """The key's code version digests the source of the chain's modules: an edit moves it."""
    src = tmp_path / "gaf.py"
    src.write_text("a = 1\n")
    before = cache.source_digest([src])
    src.write_text("a = 2\n")
    assert cache.source_digest([src]) != before
    root = Path(cache.__file__).resolve().parents[1]
    assert all((root / m).is_file() for m in cache.SOURCE_MODULES)
    assert cache.CODE_TAG in cache.code_version() and "panelaero-" in cache.code_version()


def test_the_chain_is_pure_and_the_cache_is_storage_only():
    """The arrows point one way: system -> chain, cache; cache imports no aero module, and no
    step of the chain imports the cache."""
    import ast

    def imports(path):
        out = set()
        for node in ast.walk(ast.parse(Path(path).read_text())):
            if isinstance(node, ast.ImportFrom):
                out |= {f"{node.module}.{a.name}" for a in node.names} | {node.module or ""}
            elif isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
        return out

    aero = Path(cache.__file__).parent
    assert not any(m.split(".")[-1] in ("gaf", "rfa", "chain", "mach", "dlm")
                   for m in imports(aero / "cache.py"))
    for step in sorted(aero.glob("*.py")):
        if step.name != "cache.py":
            assert not any(m.endswith("cache") for m in imports(step)), step.name


WORKER = """
import hashlib, sys
from flutter_sim import config, system
m = system.build_aeroelastic_model(config.load_fin_config(), "fm", cache_dir=sys.argv[1])
h = hashlib.sha256()
for part in (m.gaf, m.rfa, m.gust_rfa):
    for name, a in sorted(part.to_arrays().items()):
        h.update(name.encode() + a.tobytes())
print(h.hexdigest())
"""


def test_processes_that_miss_at_once_agree(tmp_path):
    """Nodes starting together on an empty cache: each computes, the atomic renames leave one
    sound entry, and every process has the same bits as a build without the cache."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [subprocess.Popen([sys.executable, "-c", WORKER, str(tmp_path)], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    digests = []
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        digests.append(out.strip())
    m = system.build_aeroelastic_model(config.load_fin_config(), "fm", cache_dir=False)
    h = hashlib.sha256()
    for part in (m.gaf, m.rfa, m.gust_rfa):
        for name, a in sorted(part.to_arrays().items()):
            h.update(name.encode() + a.tobytes())
    assert digests == [h.hexdigest()] * 3
    assert [p.name.split("-")[0] for p in tmp_path.iterdir()] == ["aero"]
    # and a fourth process reads that entry
    again = subprocess.run([sys.executable, "-c", WORKER, str(tmp_path)], env=env,
                           capture_output=True, text=True, timeout=300, check=True)
    assert again.stdout.strip() == h.hexdigest()
