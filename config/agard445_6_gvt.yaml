# AGARD 445.6 weakened model 3 on imported modes (docs/nastran.md): the equivalent plate's mode shapes (config/agard445_6.yaml, 8x8 elements) with the measured GVT
# frequencies 9.60, 38.10, 50.70, 98.50 Hz (Yates 1987) substituted.
# Regenerate the table: flutter-sim bdf modes-table --config config/agard445_6.yaml --out config/agard445_6_gvt_modes.csv --frequencies-hz 9.60,38.10,50.70,98.50
planform:
  root_chord_m: 0.5586984
  tip_chord_m: 0.3681984
  span_m: 0.762
  tip_leading_edge_x_m: 0.809625
support:
  kind: clamped
  hinge_x_m: 0.0
hinge:
  k_alpha_nm_per_rad: 0.0
fictitious_mass:
  factor: 1.0
  reference: pitch_dof_diagonal
modes:
  count: 4
damping:
  modal_damping_ratio: 0.0
aero:
  chordwise_boxes: 10
  spanwise_boxes: 12
  mach: 0.0
  reflection_plane: true
  kernel: quartic
  reference_half_chord_m: 0.2793492
  reduced_frequencies:
  - 0.0
  - 0.02
  - 0.04
  - 0.06
  - 0.08
  - 0.1
  - 0.12
  - 0.15
  - 0.2
  - 0.25
  - 0.3
  - 0.4
  - 0.5
  - 0.7
  - 1.0
  - 1.5
  - 2.0
rfa:
  lag_count: 4
  lag_bounds:
  - 0.02
  - 2.0
  k_max: 2.0
  match_steady: true
references:
  semi_root_chord_m: 0.2793492
  reference_mode: 2
  volume: frustum
sensors:
  tip_leading_edge:
    x_m: 0.809625
    y_m: 0.762
  tip_trailing_edge:
    x_m: 1.1778234
    y_m: 0.762
structure:
  source: mode_table
  path: agard445_6_gvt_modes.csv
