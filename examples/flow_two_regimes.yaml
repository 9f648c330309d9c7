# Flow calibration across two flow regimes (sliding-plane angles 35 and 45 degrees) on the flow
# device, against lab_data/flow_device_twin_regimes.csv: a SYNTHETIC regime file written by
# bench/flow_twin_regimes.py from runs at known parameters (the format a user fills in from
# their own rig; see lab_data/README.md).  Every design point runs in both regimes, and
# pragmatic congruence must hold in both at once.
#   dem-cal all examples/flow_two_regimes.yaml
name: flow_two_regimes
description: Screen five contact parameters in two regimes, CCD on the active ones, calibrate, verify in both.
scene: flow_device
fidelity: test          # 300 rocks of 2 spheres, about 25 s a run

factors:
  - {name: friction_coefficient,      low: 0.2,  high: 0.8,  unit: "-"}
  - {name: wall_friction_coefficient,      low: 0.2,  high: 0.7,  unit: "-"}
  - {name: rolling_friction_coefficient, low: 0.0,  high: 0.2,  unit: "-"}
  - {name: restitution,   low: 0.2,  high: 0.8,  unit: "-"}
  - {name: wall_restitution,   low: 0.2,  high: 0.9,  unit: "-"}

conditions:
  - {name: plane35, plane_angle_rad: 0.6109}
  - {name: plane45, plane_angle_rad: 0.7854}

responses: [mass_flow_kg_s, repose_angle_rad, rebound_distance_m]

plans:
  - {name: screen, design: plackett_burman}
  - {name: screen_fold, design: foldover, base: screen}
  - {name: rsm, design: central_composite, factors_from: screen, face: faced, center: 2}

seed: 11
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 600, retries: 1}
screening: {plan: screen_fold, level: 0.95, min_active: 2}
surrogate: {kind: polynomial, terms: screening, selection: backward, q2_threshold: 0.3}
calibration: {verify: [min_f1], replicates: 2}

targets:
  - {response: mass_flow_kg_s, file: ../lab_data/flow_device_twin_regimes.csv, per_condition: regime,
     column: mass_flow_rate_kg_s_mean, scatter_column: mass_flow_rate_kg_s_std, unit: kg/s}
  - {response: repose_angle_rad, file: ../lab_data/flow_device_twin_regimes.csv, per_condition: regime,
     column: repose_angle_deg_mean, scatter_column: repose_angle_deg_std, unit: deg}
  - {response: rebound_distance_m, file: ../lab_data/flow_device_twin_regimes.csv, per_condition: regime,
     column: rebound_distance_m_mean, scatter_column: rebound_distance_m_std, unit: m}
