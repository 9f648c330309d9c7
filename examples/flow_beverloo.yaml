# Beverloo check of the flow device: a flat-bottomed slot hopper of 8 mm spheres discharged
# through four slot widths (3.5-6.5 particle diameters) at two particle frictions; the report
# fits C and k of W = C rho_b sqrt(g) L (W0 - k d)^1.5 per friction level and sets them
# beside the published ranges.
#   dem-cal all examples/flow_beverloo.yaml
name: flow_beverloo
description: Outlet-width sweep on a flat-bottomed slot hopper; Beverloo's C and k per friction level.
scene: flow_device
fidelity: default

fixed:
  shape_stl: sphere.stl
  clump_spheres: 1
  size_m: 0.008
  size_spread: 0.1
  clump_count: 1800
  density_kg_m3: 2500
  young_modulus_Pa: 5.0e+6
  wall_friction_coefficient: 0.3
  side_wall_friction_coefficient: 0.3
  rolling_friction_coefficient: 0.02
  restitution: 0.5
  wall_restitution: 0.5
  hopper_width_m: 0.16
  depth_m: 0.064
  hopper_wall_angle_rad: 0.0
  top_height_m: 0.0
  plane_length_m: 0.0
  drop_height_m: 0.25
  bed_length_m: 0.25
  door_open_time_s: 0.35
  max_time_s: 3.0

factors:
  - {name: friction_coefficient, low: 0.3, high: 0.6, unit: "-"}

conditions:
  - {name: W28, outlet_width_m: 0.028}
  - {name: W36, outlet_width_m: 0.036}
  - {name: W44, outlet_width_m: 0.044}
  - {name: W52, outlet_width_m: 0.052}

responses: [mass_flow_kg_s, bulk_density_kg_m3, discharged_fraction, repose_angle_rad]

plans:
  - {name: sweep, design: full_factorial}

seed: 2
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 5400, retries: 0}

report:
  beverloo: {outlet: outlet_width_m, response: mass_flow_kg_s, bulk_density: bulk_density_kg_m3,
             particle_size: size_m, depth: depth_m}
