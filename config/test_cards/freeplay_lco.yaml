# An onset card: root freeplay (half-gap 0.05 deg), two damped points in turbulence, then a
# point above the linear flutter speed (140.4 m/s). There the oscillation grows out of the
# turbulence, through the freeplay-bounded stage, to the amplitude bound within about 2 s,
# where the card ends (knock-it-off: a 'diverged' run event). The monitor must call the onset
# within 1 s of the point's start and never on the damped points.
test_card:
  name: freeplay_lco
  description: "freeplay 0.05 deg: 120, 130 m/s damped, then 144 m/s above U_f"
  air_density_kg_m3: 1.225
  freeplay_deg: 0.05
  seed: 2
  defaults:
    dwell_s: 10.0
    excitation: {kind: turbulence, model: von_karman, sigma_m_s: 1.0, length_m: 50.0}
  points:
    - {airspeed_m_s: 120.0}
    - {airspeed_m_s: 130.0}
    - {airspeed_m_s: 144.0}
