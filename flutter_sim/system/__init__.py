"""The whole aeroelastic model of a fin config: structure -> modal basis -> aero chain -> model.

This is the one place that strings the core together, so the CLI, the sweeps and the ROS node
build exactly the same model from the same config:

    FinConfig --build_fin_model--> FinModel --modal_basis--> ModalBasis (direct | nominal | fm)
              --aero_chain (disk cache)--> GeneralizedAerodynamicForces Q(k), RogerFit (Eq. 8)
              --sensor_rows--> AeroelasticModel (what the state space of Eq. 18 needs)

The aerodynamic part (doublet lattice at every tabulated reduced frequency plus the Roger
fit) dominates the cost; it is cached on disk keyed by a hash of every config section it
depends on (flutter_sim.aero.chain, .cache), so a second start of the node is fast and a changed
config never reuses a stale result.
"""

from __future__ import annotations

from flutter_sim.aero.chain import aero_chain_with_gust, mach_tables
from flutter_sim.config import FinConfig, config_digest
from flutter_sim.dynamics.model import AeroelasticModel
from flutter_sim.dynamics.sensors import sensor_rows
from flutter_sim.structure.modes import BASIS_NAMES
from flutter_sim.structure.source import structure_and_basis

__all__ = ["build_aeroelastic_model"]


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
    # the one branch point of the structure: plate, Nastran deck or mode table (structure/source.py)
    fin, modes = structure_and_basis(cfg, basis, n)
    table, sound, mach = None, None, 0.0
    if cfg.aero.matched:
        # matched Mach: the tables at aero.mach_table; the model starts at the lowest Mach number;
        # each table's gust column is fitted on the common lags, its D_i interpolated in M
        table = mach_tables(cfg, basis, n, cache_dir=cache_dir, fin=fin, basis=modes)
        mach, sound = float(table.machs[0]), float(cfg.aero.speed_of_sound_m_s)
        gaf, rfa = table.gafs[0], table.fits[0]
        gust_rfa = table.gust_fit_at(mach)
    else:
        gaf, rfa, gust_rfa = aero_chain_with_gust(cfg, basis, n, cache_dir=cache_dir, fin=fin,
                                                  basis=modes)
        mach = float(cfg.aero.mach)
    sensors = sensor_rows(fin, modes, {name: (s.x_m, s.y_m) for name, s in cfg.sensors.items()})
    return AeroelasticModel(
        basis=modes,
        rfa=rfa,
        sensors=sensors,
        modal_damping_ratio=cfg.damping.modal_damping_ratio,
        gaf=gaf,
        fin=fin,
        digest=config_digest(cfg, {"basis": basis, "n_modes": n}),
        gust_rfa=gust_rfa,
        mach_table=table,
        speed_of_sound_m_s=sound,
        mach=mach,
    )
