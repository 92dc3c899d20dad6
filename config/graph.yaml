# The parameters of the whole graph, both robots, in one file.
#
# Nodes are named <robot>_<node> (legged_terrain/graph.py): terrain_graph, the launch file and
# `legged-terrain demo|process` name them so; a node started alone with `ros2 run` takes its
# section by renaming itself:
#   ros2 run legged_terrain contact_detector --ros-args -r __node:=frog_contact_detector \
#     --params-file config/graph.yaml
# Units are in the names; every parameter is documented in docs/hade_impedance.md,
# docs/frog_terrain.md and docs/gait_adaptation.md. Nodes compute on header stamps, so
# use_sim_time changes no estimate (only wall-time reporting and the classifier's staleness).

# ---------------------------------------------------------------- HADE leg (seed 000)
hade_simulator:
  ros__parameters:
    leg: hade
    ground: rigid                 # rigid, box, sand, rocks
    world: ideal                  # ideal (linear chain) or realistic (docs/hade_impedance.md)
    apply_leg_stiffness: false    # realistic world: apply gait/parameters' leg set-point (eq. 19)
    seed: 0
    real_time_factor: 1.0         # message time per wall time
    start_time_s: 1.0             # message time of the first control tick
    start_delay_s: 1.0            # wall time before publishing (discovery)
    duration_s: 0.0               # 0 = run forever
    publish_clock: true

hade_contact_detector:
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

hade_impedance_estimator:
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

hade_gait_adapter:
  ros__parameters:
    legs: [hade]
    gait_profile: none                       # one leg on a rail: only the stiffness set-point
    target_total_stiffness_n_per_m: 1500.0   # springs in series, HADE eq. (19)
    identified_leg_stiffness_n_per_m: 3113.0 # leg stiffness in force while identified (K_s)
    leg_stiffness_min_n_per_m: 300.0
    leg_stiffness_max_n_per_m: 10000.0

# ---------------------------------------------------------------- FROG-I quadruped (seed 001)
frog_simulator:
  ros__parameters:
    substrate: ESBR               # ESBR, PS1, PS2, PS3, PS4 (Tab. 1); may change at run time
    seed: 0
    real_time_factor: 1.0         # message time per wall time
    publish_clock: true
    publish_period_s: 0.01        # wall period of the publishing timer

frog_feature_extractor:
  ros__parameters:
    legs: [rf, lf, rh, lh]
    joints: [hip, knee]
    window_s: 2.2                 # colliding + stance window after touchdown (Sec. 4.2)
    sample_rate_hz: 500.0
    min_sample_fraction: 0.9      # windows with fewer samples are dropped (counted)
    touchdown_source: force       # force (detected here, as in training) or contact
    touchdown_on_n: 40.0
    touchdown_off_n: 15.0
    touchdown_min_air_s: 0.25
    force_threshold_v: 3.0        # k_f of eq. (16)
    error_threshold_deg: 1.0      # k_e1, k_e2 of eq. (17)
    fsr_supply_v: 5.0             # FSR divider: V = supply * F / (F + half_force)
    fsr_half_force_n: 120.0

frog_substrate_classifier:
  ros__parameters:
    model_path: ''                # '' = the shipped frog_terrain/data/frog_default_model.npz
    k: 0                          # 0 = the model's k (3)
    min_confidence: 0.5           # under it: STATUS_LOW_CONFIDENCE
    stale_after_s: 10.0           # node time without a step before STATUS_STALE (0 = never)
    legs: [rf, lf, rh, lh]        # <leg>/impedance topics for the stiffness/damping fields

frog_contact_detector:
  ros__parameters:
    legs: [rf, lf, rh, lh]
    initial_phase: auto           # FROG-I starts standing; the detector learns each foot
    offset_known: true            # FSRs read 0 N in the air: no offset to learn
    initial_offset_n: 0.0
    init_duration_s: 0.05
    threshold_sigma: 5.0
    min_threshold_n: 10.0
    hysteresis: 0.5
    debounce_samples: 3
    settle_s: 0.05
    steady_window_s: 0.1

frog_impedance_estimator:         # the seeds fused: HADE's estimator on FROG-I's legs
  ros__parameters:
    legs: [rf, lf, rh, lh]
    # penetration: the hip-to-shank-end extension of the thigh and shank (0.39 m each); the
    # knee angle is measured from the thigh backwards, so it enters the chain negated
    rf.displacement_joints: [rf_hip, rf_knee]
    rf.displacement_link_lengths_m: [0.39, 0.39]
    rf.displacement_joint_signs: [1.0, -1.0]
    lf.displacement_joints: [lf_hip, lf_knee]
    lf.displacement_link_lengths_m: [0.39, 0.39]
    lf.displacement_joint_signs: [1.0, -1.0]
    rh.displacement_joints: [rh_hip, rh_knee]
    rh.displacement_link_lengths_m: [0.39, 0.39]
    rh.displacement_joint_signs: [1.0, -1.0]
    lh.displacement_joints: [lh_hip, lh_knee]
    lh.displacement_link_lengths_m: [0.39, 0.39]
    lh.displacement_joint_signs: [1.0, -1.0]
    publish_provisional: false    # only FINAL estimates are read (classifier, gait adapter)
    # the same contact detection as frog_contact_detector (sample-exact gating)
    initial_phase: auto
    offset_known: true
    initial_offset_n: 0.0
    init_duration_s: 0.05
    threshold_sigma: 5.0
    min_threshold_n: 10.0
    hysteresis: 0.5
    debounce_samples: 3
    settle_s: 0.05
    steady_window_s: 0.1

frog_gait_adapter:
  ros__parameters:
    legs: [rf, lf, rh, lh]
    target_total_stiffness_n_per_m: 1500.0
    min_confidence: 0.5
    hysteresis_count: 2
    terrain_stale_after_s: 10.0
