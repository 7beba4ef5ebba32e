# The rehearsal card: Mach 0 (matched Mach is below 0.41 at these speeds), sea level, linear
# hinge. 100 -> 136 m/s in 4 m/s steps (the last point at or below 138), 20 s per point, von
# Karman turbulence sigma_w 1 m/s (L_w 50 m) at every point, and on the actuator a multisine
# (Schroeder phases) of 0.6 deg over 60-170 Hz on a 0.25 Hz grid: periodic in 4 s, the
# period the monitor's input-output estimate averages over (MonitorSettings.io_period_s).
# The linear flutter speed of the default fin is 140.4 m/s (flutter_sim.analysis.flutter).
# Why 0.6 deg (0.3 before issue 15): the exact von Karman filter puts 2.2-2.3 x the gust power
# of Campbell's at the 114-121 Hz flutter band (dynamics/gusts.py, at 116-128 m/s), and the
# turbulence response is the noise of the input-output estimate: at 0.3 deg the damping
# errors grew 1.5 x and the U_f predicted after 128 m/s missed by 4.5 %. Twice the amplitude
# gives the excitation 4 x the power, 1.8 x its old ratio to the turbulence at the band
# (tests/test_monitor_card.py: U_f error 1.9 %, damping errors <= 2.1 %).
test_card:
  name: default
  description: "100 to 136 m/s in 4 m/s steps, 20 s dwell, von Karman 1 m/s + 0.6 deg multisine"
  air_density_kg_m3: 1.225
  freeplay_deg: 0.0
  seed: 1
  defaults:
    dwell_s: 20.0
    excitation:
      kind: multisine
      amplitude_deg: 0.6
      frequencies_hz: {from_hz: 60.0, to_hz: 170.0, step_hz: 0.25}
      turbulence_sigma_m_s: 1.0
      model: von_karman
      length_m: 50.0
  sweep: {from_m_s: 100.0, to_m_s: 138.0, step_m_s: 4.0}
