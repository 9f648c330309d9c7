# Metadata for flow_device_twin_regimes.csv
source: >-
  SYNTHETIC, not a measurement. Written by bench/flow_twin_regimes.py: the flow device
  (yade_scenes/flow_device.py, fidelity test) run at known parameters friction_coefficient 0.45,
  wall_friction_coefficient 0.35, rolling_friction_coefficient 0.08, restitution 0.45, wall_restitution 0.6, three
  seeds per regime. It shows the format of a device measurement file and is the reference of
  examples/flow_two_regimes.yaml, which should recover those parameters.
format: wide, one row per regime (flow condition); per response <response>_mean, _std, _n
units:
  plane_angle_deg: deg (documentation of the regime; the study's conditions set the angle)
  mass_flow_rate_kg_s_*: kg/s
  repose_angle_deg_*: deg
  rebound_distance_m_*: m
replicates: 3 per regime (seeds 100-102), summarised as mean, sample standard deviation, count
used_by: examples/flow_two_regimes.yaml (targets with per_condition: regime, scatter_column)
