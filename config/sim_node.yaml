# Parameters of sim_node (flutter_sim/ros/parameters.py has each one's units and range):
#   sim_node --ros-args --params-file config/sim_node.yaml
# Doubles are written with a decimal point (sim_node also takes integers for them).
# use_sim_time (rclpy's own; true = follow an external /clock) may be added, as a dump has it.
/**:
  ros__parameters:
    airspeed: 130.0              # [m/s]; live
    air_density: 1.225           # [kg/m^3]; live
    freeplay_deg: 0.005          # half-gap s [deg]; live (gap ratio 0.05 with the pitch below)
    initial_pitch_deg: 0.1       # rigid root pitch alpha0 [deg]; a change restarts the run
    modal_damping_ratio: 0.0     # structural zeta per mode; live
    real_time_factor: 1.0        # sim seconds per wall second
    sample_rate_hz: 2000         # integration rate [Hz] (sample_block, bag); restarts the run
    publish_rate_hz: 400         # root_pitch, tip_accel/* [Hz], anti-aliased; divides sample_rate_hz
    duration_s: 0.0              # sim time to run, then close the bag and exit (0 = until stopped)
    noise_std: 0.0               # sensor noise, in each channel's SI unit
    noise_seed: 0
    record: true                 # a rosbag2/MCAP bag per run
    record_dir: runs
    fin_config: ""               # empty = the packaged config/fin.yaml
    basis: fm                    # fm | direct | nominal
    test_card: ""                # a test card YAML to fly (config/test_cards/); empty = none
    publish_clock: false
    # inputs (topics pitch_command [rad] and hinge_moment_disturbance [N m] drive them)
    airspeed_rate: 0.0           # [m/s per s] toward airspeed; 0 = a step; live
    actuator_bandwidth_hz: 100.0 # pitch actuator [Hz]; the actuator settings restart the run
    actuator_order: 2            # 1 or 2
    actuator_damping_ratio: 0.7  # order 2
    actuator_rate_limit_deg_s: 0.0    # 0 = none
    actuator_position_limit_deg: 0.0  # 0 = none
    command_timeout_s: 0.0       # sim time without pitch_command before the action (0 = never)
    command_timeout_action: hold # hold | zero
    command_wait_s: 0.0          # > 0: lockstep with the pitch_command publisher (wall s per sample, at most)
    excitation_type: none        # none | sine | chirp_linear | chirp_log | multisine | doublet | impulse; live
    excitation_amplitude_deg: 0.01
    excitation_f0_hz: 20.0
    excitation_f1_hz: 200.0
    excitation_start_s: 0.0      # after the change (or the run start)
    excitation_duration_s: 1.0
    excitation_tones: 8          # multisine
    # gusts (issue 9): continuous turbulence and the 1-cosine gust of ~/fire_gust
    turbulence_model: none       # none | von_karman | dryden; live
    turbulence_sigma_m_s: 1.0    # intensity sigma_w [m/s]
    turbulence_length_m: 50.0    # scale length L_w [m]
    turbulence_seed: 0           # the same seed gives the same gusts
    gust_gradient_m: 1.0         # ~/fire_gust: gradient distance H [m]
    gust_amplitude_m_s: 1.0      # ~/fire_gust: peak vertical velocity w0 [m/s]
