# HPGR edges: cheek plates against open roll ends on the whole width of a narrow machine
# (D 0.75 m, b 0.06 m, so that the edges are a large part of it and the run stays short).
# Expectations: without cheek plates material bypasses the rolls at the edges, and the pressure
# at the edges falls relative to the centre (the edge effect); the report says whether they hold.
#   dem-cal all examples/hpgr_cheek_plates.yaml
name: hpgr_cheek_plates
description: Cheek plates on and off on the whole width; edge pressure and bypass.
scene: hpgr
fidelity: test

fixed:
  roll_width_m: 0.06
  map_width_bins: 10
  max_time_s: 0.4
  steady_start_s: 0.2

factors:
  - {name: wall_friction_coefficient, low: 0.6, high: 0.8, unit: "-"}

conditions:
  - {name: cheek_plates, edges: cheek_plates}
  - {name: open, edges: open}

responses: [working_gap_m, mass_flow_kg_s, bypass_mass_flow_kg_s, bypass_fraction, edge_pressure_ratio,
            peak_pressure_Pa, pressing_force_N, power_W, specific_energy_J_kg, flake_density_kg_m3]

plans:
  - {name: two, design: full_factorial, levels: 2}   # the edge comparison at two roll frictions

seed: 4
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 5400, retries: 0}
report:
  expectations:
    - {x: edges, order: [cheek_plates, open], response: bypass_fraction, trend: increasing}
    - {x: edges, order: [cheek_plates, open], response: edge_pressure_ratio, trend: decreasing}
