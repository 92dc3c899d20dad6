# Node parameters of the FROG-I graph (frog_terrain): frog_simulator -> feature_extractor ->
# substrate_classifier (-> gait_adapter, configured by its owner). Use with
#   ros2 run legged_terrain <node> --ros-args --params-file config/frog.yaml
# Every parameter is documented in docs/frog_terrain.md; units are in the names. The values are
# the nodes' defaults. Set use_sim_time: true on the consumers when a simulator or a bag replay
# publishes /clock (only the classifier's staleness timer reads the node clock; features and
# labels come from header stamps whatever the clock).

frog_simulator:
  ros__parameters:
    substrate: ESBR               # ESBR, PS1, PS2, PS3, PS4 (Tab. 1); may change at run time
    seed: 0
    real_time_factor: 1.0         # message time per wall time
    publish_clock: true
    publish_period_s: 0.01        # wall period of the publishing timer

feature_extractor:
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

substrate_classifier:
  ros__parameters:
    model_path: ''                # '' = the shipped frog_terrain/data/frog_default_model.npz
    k: 0                          # 0 = the model's k (3)
    min_confidence: 0.5           # under it: STATUS_LOW_CONFIDENCE
    stale_after_s: 10.0           # node time without a step before STATUS_STALE (0 = never)
    legs: [rf, lf, rh, lh]        # <leg>/impedance topics for the stiffness/damping fields
