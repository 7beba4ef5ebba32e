"""Where the fin's structure comes from: the plate of the config, a Nastran deck, or a mode table.

``config.FinConfig.structure`` (None: the plate of thickness, material and mesh; ``bdf``:
structure/bdf.py; ``mode_table``: structure/imported_modes.py). system/ asks this module for
the FE model (or its stand-in) and the modal basis, so the rest of the chain does not know which.
"""

from __future__ import annotations

from flutter_sim import config

__all__ = ["structure_fin_model", "structure_and_basis"]


def structure_fin_model(cfg: config.FinConfig):
    """The FinModel of a config with a ``structure`` section (bdf only: a mode table has none)."""
    if cfg.structure_source == "bdf":
        from flutter_sim.structure.bdf import fin_model_from_config

        return fin_model_from_config(cfg)
    raise config.ConfigError(f"structure.source: {cfg.structure_source!r} has no FE model (the "
                             f"mode table is a modal model; the FE commands need a plate or a deck)")


def structure_and_basis(cfg: config.FinConfig, basis: str, n_modes: int):
    """(fin, ModalBasis) of a config: the FE model and its basis ``basis``, or the mode table's
    splined structure and its own modes (basis must then be 'direct')."""
    if cfg.structure_source == "mode_table":
        if basis != "direct":
            raise config.ConfigError(f"basis {basis!r}: a mode table gives its own modes; use "
                                     f"the direct basis")
        from flutter_sim.structure.imported_modes import imported_structure

        return imported_structure(cfg, n_modes)
    from flutter_sim.structure.fin import build_fin_model
    from flutter_sim.structure.modes import modal_basis

    fin = build_fin_model(cfg)
    return fin, modal_basis(fin, basis, n_modes, fm_factor=cfg.fictitious_mass.factor,
                            fm_reference=cfg.fictitious_mass.reference)
