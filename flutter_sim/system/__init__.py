"""The whole aeroelastic model of a fin config: structure -> modal basis -> aero chain -> model.

This is the one place that strings the core together, so the CLI, the sweeps and the ROS node
build exactly the same model from the same config:

    FinConfig --structure_model--> FinModel, ModalBasis (direct | nominal | fm), their inputs
              --aero_model (the disk memo around chain.aero_chain)--> AeroChain:
                  GeneralizedAerodynamicForces Q(k), RogerFit (Eq. 8), gust fit, Mach tables
              --sensor_rows--> AeroelasticModel (what the state space of Eq. 18 needs)

The aerodynamic part (doublet lattice at every tabulated reduced frequency plus the Roger
fit) dominates the cost; :data:`aero_model` memoises it on disk at this one boundary
(aero/cache.memoised), so a second start of the node is fast and a changed config or code
never reuses a stale result. Its key hashes ``structure`` (plain data naming everything the
FinModel and ModalBasis were built from: :func:`structure_model` gives it), the ``aero`` and
``rfa`` sections, the fit settings that are not config and the code version; it does not hash
the FinModel and ModalBasis themselves (eigenvectors differ in their last bits between BLAS
thread counts), but a hit is used only when its stored mode shapes agree with the basis's.
"""

from __future__ import annotations

from flutter_sim.aero import cache, chain
from flutter_sim.config import FinConfig, config_digest
from flutter_sim.dynamics.model import AeroelasticModel
from flutter_sim.dynamics.sensors import sensor_rows
from flutter_sim.structure.modes import BASIS_NAMES
from flutter_sim.structure.source import structure_and_basis

__all__ = ["build_aeroelastic_model", "structure_model", "aero_model", "STRUCTURE_SECTIONS"]

#: config sections the plate FE model and its modal bases are built from
STRUCTURE_SECTIONS = ("planform", "thickness", "material", "mesh", "support", "hinge",
                      "fictitious_mass")


def structure_model(cfg: FinConfig, basis: str, n_modes: int):
    """(FinModel, ModalBasis, inputs): where the structure comes from, and ``inputs``, the plain
    data :data:`aero_model` keys on in their place (the source, the config sections it reads,
    the basis and N). A new structure source branches here and names all of its inputs."""
    # plate, Nastran deck or mode table (structure/source.py); a deck or table is named by its
    # structure section (path and the SHA-256 of its bytes, taken at load)
    fin, modes = structure_and_basis(cfg, basis, n_modes)
    inputs = {"source": "plate", "basis": basis, "n_modes": int(n_modes),
              **{name: getattr(cfg, name) for name in STRUCTURE_SECTIONS}}
    if getattr(cfg, "structure", None) is not None:
        inputs["source"] = cfg.structure.source
        inputs["structure"] = cfg.structure
    return fin, modes, inputs


@cache.memoised("aero", chain.AeroChain, ignore=("fin", "basis"), check=chain.computed_on)
def aero_model(structure: dict, aero, rfa, fixed_fit_settings: dict, fin, basis
               ) -> chain.AeroChain:
    """chain.aero_chain(fin, basis, aero, rfa, fixed_fit_settings), memoised on disk.

    structure: plain data naming what ``fin`` and ``basis`` were built from (hashed in their
    place, :func:`structure_model`); aero, rfa: the config sections; fixed_fit_settings: the
    fit settings that are not config (chain.FIXED_FIT_SETTINGS). Keyword ``cache_dir``: None =
    $FLUTTER_SIM_CACHE or ~/.cache/flutter_sim, a path, or False (no cache).
    ``aero_model.key(...)`` (same arguments) is the key of a call.
    """
    return chain.aero_chain(fin, basis, aero, rfa, fixed_fit_settings)


def build_aeroelastic_model(cfg: FinConfig, basis: str = "fm", cache_dir=None,
                            n_modes: int | None = None) -> AeroelasticModel:
    """The aeroelastic model of ``cfg`` in the modal basis ``basis`` ('direct'|'nominal'|'fm').

    cache_dir: where the aero chain is cached (None: $FLUTTER_SIM_CACHE or
    ~/.cache/flutter_sim; False: no cache). n_modes: number of modes N (default
    cfg.modes.count; the paper's flutter analysis uses 6). The model's sensors are the config's
    ``sensors`` points; its digest identifies the config, basis and N it was built from.
    With ``aero.mach: matched`` the model carries the Mach tables (model.at_mach(M),
    model.mach_at(U) = U / a) and starts at the lowest table Mach number.
    """
    if basis not in BASIS_NAMES:
        raise ValueError(f"basis {basis!r} is not one of {', '.join(BASIS_NAMES)}")
    n = cfg.modes.count if n_modes is None else int(n_modes)
    fin, modes, structure = structure_model(cfg, basis, n)
    aero = aero_model(structure, cfg.aero, cfg.rfa, chain.FIXED_FIT_SETTINGS, fin=fin,
                      basis=modes, cache_dir=cache_dir)
    table = aero.mach_table
    sensors = sensor_rows(fin, modes, {name: (s.x_m, s.y_m) for name, s in cfg.sensors.items()})
    return AeroelasticModel(
        basis=modes,
        rfa=aero.rfa,
        sensors=sensors,
        modal_damping_ratio=cfg.damping.modal_damping_ratio,
        gaf=aero.gaf,
        fin=fin,
        digest=config_digest(cfg, {"basis": basis, "n_modes": n}),
        gust_rfa=aero.gust_rfa,
        mach_table=table,
        # matched Mach: the model starts at the lowest table Mach number
        speed_of_sound_m_s=None if table is None else float(cfg.aero.speed_of_sound_m_s),
        mach=float(cfg.aero.mach) if table is None else float(table.machs[0]),
    )
