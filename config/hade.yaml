# Node parameters of the HADE graph (hade_impedance): hade_simulator -> contact_detector,
# impedance_estimator. Use with
#   ros2 run legged_terrain <node> --ros-args --params-file config/hade.yaml
# Every parameter is documented in docs/hade_impedance.md; units are in the names.

hade_simulator:
  ros__parameters:
    leg: hade
    ground: rigid                 # rigid, box, sand, rocks
    seed: 0
    real_time_factor: 1.0         # message time per wall time
    start_time_s: 1.0             # message time of the first control tick
    start_delay_s: 1.0            # wall time before publishing (discovery)
    duration_s: 0.0               # 0 = run forever
    publish_clock: true

contact_detector:
  ros__parameters:
    legs: [hade]
    initial_phase: contact        # HADE starts resting on the ground (incremental encoders)
    initial_load_n: 98.1          # its weight on the foot at start (10 kg), N
    init_duration_s: 0.05
    threshold_sigma: 5.0
    min_threshold_n: 2.0
    hysteresis: 0.5
    debounce_samples: 3
    settle_s: 0.02
    steady_window_s: 0.05

impedance_estimator:
  ros__parameters:
    legs: [hade]
    identification_rate_hz: 200.0   # Sec. 4.1, Figs. 5-6
    forgetting_factor: 0.996        # Sec. 4.1, Figs. 7-8
    model_form: displacement        # eqs. (5)-(7), Table 1
    algorithm: ud                   # Bierman's U-D factorization
    resample: mean
    warm_start: false               # reset at each touchdown (idle state, Fig. 1)
    initial_variance: 1.0e6
    convergence_band: 0.05
    convergence_hold_s: 0.05
    min_samples: 5
    min_contact_s: 0.02
    join_window_s: 0.1
    publish_provisional: true
    hade.displacement_joints: [hade_rail, hade_hip, hade_knee]
    hade.displacement_gains: [-1.0, 0.5, 0.5]
    # the same contact detection as contact_detector (sample-exact gating)
    initial_phase: contact
    initial_load_n: 98.1
    init_duration_s: 0.05
    threshold_sigma: 5.0
    min_threshold_n: 2.0
    hysteresis: 0.5
    debounce_samples: 3
    settle_s: 0.02
    steady_window_s: 0.05
