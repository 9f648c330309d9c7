# The rectangular hopper of Anand et al. (2008) on the flow device's geometry (hopper wall angle 0,
# no sliding plane): 6,790 glass spheres of 2.24 mm discharging through a 25.1 mm slot across a
# 5.6 mm depth (periodic in the reference; here frictionless side walls).  Calibrates the
# particle friction and restitution against the reference curve's mass flow, 81.5 g/s
# (lab_data/hopper_anand2008_summary.csv, computed from the curve with dem-cal's estimator).
#   dem-cal all examples/flow_anand_hopper.yaml      (5 runs; 22-33 min each on a loaded 2-core machine)
name: flow_anand_hopper
description: Anand et al. (2008) rectangular hopper - calibrate friction and restitution on the mass flow.
scene: flow_device
fidelity: default

fixed:
  shape_stl: sphere.stl
  clump_spheres: 1
  size_m: 0.00224
  size_spread: 0.0
  clump_count: 6790
  density_kg_m3: 2500
  young_modulus_Pa: 1.0e+6       # as Lethe's reproduction
  poisson_ratio: 0.3
  wall_friction_coefficient: 0.2
  wall_restitution: 0.9
  side_wall_friction_coefficient: 0.0        # stands in for the periodic depth
  rolling_friction_coefficient: 0.1786       # Lethe's constant rolling-resistance coefficient
  hopper_width_m: 0.12544
  depth_m: 0.0056
  outlet_width_m: 0.025088
  hopper_wall_angle_rad: 0.0     # flat-bottomed ("90 degree") hopper
  top_height_m: 0.0
  plane_length_m: 0.0            # no plane and no wall: the stream falls onto the floor
  drop_height_m: 0.3
  bed_length_m: 0.3
  surface_bin_m: 0.01
  door_open_time_s: 0.4
  max_time_s: 1.6                # 1.2 s of discharge: the steady window (20-80 %) is over by then

factors:
  - {name: friction_coefficient,    low: 0.1, high: 0.4,  unit: "-"}
  - {name: restitution, low: 0.5, high: 0.95, unit: "-"}

responses: [mass_flow_kg_s, discharged_mass_kg, bulk_density_kg_m3]

plans:
  - {name: lhs, design: latin_hypercube, n: 4, seed: 3}

seed: 5
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
# Mass flow in friction_coefficient alone: the four LHS runs show no restitution effect (as the thesis found),
# and friction + restitution on four points leaves one degree of freedom (Q^2 -0.27 measured).
surrogate: {kind: polynomial, terms: [friction_coefficient], selection: null, q2_threshold: 0.0}
calibration: {verify: [min_f1], replicates: 1}

targets:
  - response: mass_flow_kg_s
    file: ../lab_data/hopper_anand2008_summary.csv
    column: value
    where: {quantity: mass_flow_rate}
    unit: g/s
    tolerance: 0.1
    tolerance_kind: relative
