"""Fig. 10 from escapes (flutter_sim.analysis.escape): escape times over initial conditions, the
fraction that escaped, and the first / median / all escape speeds per gap ratio."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flutter_sim.analysis.escape import EscapeMap, escape_map, escape_time, write_escape_csv, write_escape_json

NAN = float("nan")



def test_escape_speeds_from_fractions():
    # one gap ratio, speeds 150..154: escapes 0/2, 1/2, 0/2 (a late window), 2/2, 2/2
    t = np.array([[[NAN, NAN], [3.0, NAN], [NAN, NAN], [1.0, 2.0], [0.5, 0.6]]])
    m = EscapeMap(np.array([0.2]), np.arange(150.0, 155.0), t, 8.0,
                  np.radians([0.099, 0.101]), math.radians(0.1), 140.4)
    np.testing.assert_allclose(m.fraction()[0], [0.0, 0.5, 0.0, 1.0, 1.0])
    sp = m.speeds()
    assert sp["first"][0] == 151.0           # the first escape
    assert sp["median"][0] == 153.0          # from here on at least half, at every higher speed
    assert sp["all"][0] == 153.0
    never = EscapeMap(np.array([0.2]), np.arange(150.0, 152.0), np.full((1, 2, 2), NAN), 8.0,
                      np.radians([0.099, 0.101]), math.radians(0.1), 140.4)
    assert all(math.isnan(v[0]) for v in never.speeds().values())


def test_escape_map_of_the_fin(fm_model, tmp_path):
    # gap ratio 0.2 (Fig. 7): bounded chaos at 150 m/s, abrupt divergence at 156 m/s; below
    # U_f (140.4 m/s) nothing is run, nothing escapes
    m = escape_map(fm_model, [0.2], [135.0, 150.0, 156.0], record_s=2.0, n_initial=3,
                   linear_flutter_speed_m_s=140.4, workers=1, progress=False)
    f = m.fraction()[0]
    assert f[0] == 0.0 and f[1] == 0.0 and f[2] == 1.0
    assert np.all(m.escape_time_s[0, 2] < 1.0)
    assert m.speeds()["median"][0] == 156.0
    data = json.loads(write_escape_json(m, tmp_path / "e.json").read_text())
    assert data["median_escape_speed_m_s"] == [156.0]
    assert write_escape_csv(m, tmp_path / "e.csv").read_text().count("\n") == 2
    from flutter_sim.plots.nonlinear import plot_escape

    assert plot_escape(m, tmp_path / "e.png").stat().st_size > 1000
    # the same case through escape_time
    assert escape_time(fm_model, 156.0, 0.2 * math.radians(0.1), math.radians(0.1), 2.0) == \
        pytest.approx(m.escape_time_s[0, 2, 1])
    with pytest.raises(ValueError, match="n_initial"):
        escape_map(fm_model, [0.2], [150.0], n_initial=0)
