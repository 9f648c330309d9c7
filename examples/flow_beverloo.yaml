# Beverloo check of the flow device: a flat-bottomed slot hopper of 5 mm spheres discharged
# through five slot widths (3.5-7 particle diameters) at two particle frictions; the report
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
  size_m: 0.005
  size_spread: 0.1
  clump_count: 2000
  density_kg_m3: 2500
  young_modulus_Pa: 5.0e+6
  friction_pw: 0.3
  side_wall_friction: 0.3
  rolling_friction: 0.02
  restitution_pp: 0.5
  restitution_pw: 0.5
  hopper_width_m: 0.1
  depth_m: 0.04
  hopper_wall_angle_rad: 0.0
  top_height_m: 0.0
  plane_length_m: 0.0
  drop_height_m: 0.25
  bed_length_m: 0.2
  door_open_time_s: 0.35
  max_time_s: 3.5

factors:
  - {name: friction_pp, low: 0.3, high: 0.6, unit: "-"}

conditions:
  - {name: W17, outlet_width_m: 0.0175}
  - {name: W20, outlet_width_m: 0.020}
  - {name: W25, outlet_width_m: 0.025}
  - {name: W30, outlet_width_m: 0.030}
  - {name: W35, outlet_width_m: 0.035}

responses: [mass_flow_rate_kg_s, bulk_density_kg_m3, discharged_fraction, repose_angle_rad]

plans:
  - {name: sweep, design: full_factorial}

seed: 2
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 1800, retries: 0}

report:
  beverloo: {outlet: outlet_width_m, response: mass_flow_rate_kg_s, bulk_density: bulk_density_kg_m3,
             particle_size: size_m, depth: depth_m}
