# Parameters of stability_node (shoulder_ros). Use with
#   ros2 run shoulder_ros stability_node --ros-args --params-file config/stability_node.yaml
# The key /** applies the file to the node whatever its name and namespace (a params file only
# reaches the nodes of the process it is given to), and works with `ros2 param load` too.
# Units: SI, degrees where the name ends in _deg. Types matter: write doubles with a decimal
# point (5.0, not 5). Full descriptions, ranges and topics: docs/node.md.
/**:
  ros__parameters:
    # -- input and outputs (read-only) --
    joint_names:                     # plane of elevation, elevation, axial rotation (ISB YXY, rad)
      - humerothoracic_plane_of_elevation
      - humerothoracic_elevation
      - humerothoracic_axial_rotation
    elbow_joint_name: ""             # JointState name of the elbow flexion [rad]; empty: elbow extended
    queue_depth: 2000                # best-effort joint_states history: 2 s of a 1 kHz stream
    frame_id: glenoid                # frame of every output
    output_topics:                   # per-sample topics published ([]: only markers and diagnostics)
      - glenohumeral/contact_force
      - glenohumeral/rotator_cuff_force
      - glenohumeral/deltoid_force
      - muscle_forces
      - glenohumeral/muscle_forces
      - anterior_instability
      - stability
    wrench_frame_id: humerus         # interaction_wrench in the humerus frame
    wrench_sensor_frame: ""          # a force sensor's frame also accepted (empty: none), transformed with:
    wrench_sensor_translation: [0.0, 0.0, 0.0]       # sensor origin in the humerus frame [m]
    wrench_sensor_rotation: [0.0, 0.0, 0.0, 1.0]     # sensor orientation in the humerus frame, quaternion x y z w
    diagnostics_period_s: 1.0

    # -- model (read-only) --
    model_config: ""                 # model file; empty: the preset's
    preset: default                  # used when model_config is empty: default or paper
    # Model settings left out here keep the model file's values. Uncomment to override one
    # (the values shown are those of the default model):
    # side: right                    # right or left
    # sex: male                      # de Leva segment tables
    # body_mass_kg: 75.0
    # geometry_scale: 1.0
    # arm_length_m: 0.6368
    # head_radius_m: 0.02454
    # max_stress: 900000.0           # Pa
    # muscle_set: extended
    # rhythm_model: inman_2to1       # inman_2to1 or de_groot_brand_2001
    # rhythm_ratio: 2.0
    # rhythm_onset_deg: 30.0
    # gravity_direction: [0.0, -1.0, 0.0]   # thorax frame; supine patient: [-1.0, 0.0, 0.0]
    # gravity_mps2: 9.80665
    # cutoff_hz: 10.0                # rate estimator bandwidth (delay: docs/node.md)
    # max_gap_s: 0.25
    # session_gap_s: 2.0             # a longer stamp gap is a pause between sessions, not loss
    # load_sharing_mode: paper       # paper, constrained or penalty
    # penalty_weight: 1.0
    # region_sides: 16
    # stability_demand: true

    # -- safety (read-only) --
    lock_stability_settings: false   # true: threshold_deg and hysteresis_deg are fixed at start, a run-time change is refused

    # -- changeable at run time (ros2 param set) --
    # threshold_deg: 0.0             # anterior margin below which the state is unstable
    # hysteresis_deg: 2.0            # margin above the threshold needed to return to stable
    # min_compression_bw: 0.02       # joint compression [body weights] below which there is no valid estimate
    # stability_measure: margin      # margin or capacity (read-only)
    # capacity_threshold: 1.0        # capacity measure (read-only)
    # capacity_hysteresis: 0.05      # capacity measure (read-only)
    # muscle_force_length: true      # capacity measure: fibre force-length and passive forces (read-only)
    # force_length_curves: millard_2012   # or thelen_2003 (read-only)
    # hand_load_kg: 0.0              # until a hand_load message arrives
    # wrench_point: [0.0, -0.618698, 0.0]   # humerus frame [m]; default: centre of mass of the hand
    load_timeout_s: 0.5              # hand_load / interaction_wrench older than this lapse to zero
    marker_rate_hz: 30.0             # 0: no markers
    stale_timeout_s: 1.0             # diagnostics STALE after this long without input
