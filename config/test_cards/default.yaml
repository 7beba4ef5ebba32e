# The rehearsal card: Mach 0 (matched Mach at these speeds is below 0.41), sea level, linear hinge.
# 100 -> 138 m/s in 4 m/s steps, 20 s per point, von Karman turbulence sigma_w 1 m/s, L_w 50 m.
# The linear flutter speed of the default fin is 140.4 m/s (flutter_sim.analysis.flutter).
test_card:
  name: default
  description: "100 to 138 m/s in 4 m/s steps, 20 s dwell, von Karman turbulence 1 m/s"
  air_density_kg_m3: 1.225
  freeplay_deg: 0.0
  seed: 1
  defaults:
    dwell_s: 20.0
    excitation: {kind: turbulence, model: von_karman, sigma_m_s: 1.0, length_m: 50.0}
  sweep: {from_m_s: 100.0, to_m_s: 138.0, step_m_s: 4.0}
