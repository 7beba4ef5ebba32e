"""pyNastran, imported in one place.

pyNastran 1.4.1 (the newest release) declares numpy < 2 and calls ``np.in1d``, which numpy 2.4
removed; ``np.isin`` is the same function under its current name (numpy 2.0 release notes). The
alias is set only when numpy lacks it, before pyNastran is imported, so the rest of pyNastran's
BDF and OP2 readers run unchanged on this venv's numpy. Install pyNastran without letting pip
downgrade numpy: ``pip install --no-deps pyNastran cpylog docopt-ng colorama``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bdf_module", "case_control_deck"]


def _shim() -> None:
    if not hasattr(np, "in1d"):
        np.in1d = np.isin  # noqa: NPY201 - the alias pyNastran 1.4.1 needs (see module docstring)


def bdf_module():
    """pyNastran.bdf.bdf (BDF, read_bdf), with the numpy alias set."""
    _shim()
    try:
        from pyNastran.bdf import bdf
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise RuntimeError("pyNastran is not installed: pip install --no-deps pyNastran cpylog "
                           "docopt-ng colorama") from exc
    return bdf


def case_control_deck(lines: list[str]):
    """pyNastran's CaseControlDeck of the given lines."""
    _shim()
    from pyNastran.bdf.case_control_deck import CaseControlDeck

    return CaseControlDeck(lines)
