# Cone crusher section: liner wear on the shipped laboratory chamber.  Three concaves: new (CSS
# 10.0 mm), worn by up to 4 mm in the lower chamber (the CSS opens to 11.8 mm), and worn with the
# CSS compensated (the worn concave lowered 6.5 mm, what raising the mantle does).  Capacity and
# bond breakage rate for each.  Expectations: the worn chamber passes more and coarser material than
# the new one; compensating the CSS makes the product finer again.  Test fidelity run for 0.8 s (the
# dense first fill stands by 0.1 s, the chamber's mass is level from ~0.2 s; steady window the whole
# cycles after 0.3 s, past one residence time), at 8 and 12 Hz.
#   dem-cal all examples/cone_crusher_liner_wear.yaml
name: cone_crusher_liner_wear
description: Capacity, breakage rate and product for new, worn and compensated concaves.
scene: cone_crusher
fidelity: test
fixed:
  sector_angle_rad: 1.047  # the 60 degree sector the numbers of docs/scenes/cone_crusher.md ran at (the test level's is 30)
  max_time_s: 0.8
  steady_start_s: 0.3

conditions:
  - {name: new, concave_profile: lab_concave_new.csv}
  # the hydroset lifts the mantle to css_m: the worn concave at the new liner's mantle height has a
  # CSS of 11.79 mm (crusher_chamber.gap_at), so that is the worn, uncompensated machine
  - {name: worn, concave_profile: lab_concave_worn.csv, css_m: 0.01179}
  - {name: worn_compensated, concave_profile: lab_concave_worn_compensated.csv}

factors:
  - {name: eccentric_frequency_Hz, low: 8.0, high: 12.0, unit: Hz}

responses: [mass_flow_kg_s, throughput_t_h, bond_breakage_rate_1_s, broken_bond_fraction, product_p50_m, product_p80_m,
            power_W, specific_energy_J_kg, css_kinematic_m, mass_in_chamber_kg]

plans:
  - {name: two_speeds, design: full_factorial, levels: 2}   # 8 and 12 Hz for each concave

seed: 5
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
report:
  expectations:
    - {x: concave_profile, order: [lab_concave_new.csv, lab_concave_worn.csv], response: mass_flow_kg_s, trend: increasing}
    - {x: concave_profile, order: [lab_concave_new.csv, lab_concave_worn.csv], response: product_p80_m, trend: increasing}
    - {x: concave_profile, order: [lab_concave_worn.csv, lab_concave_worn_compensated.csv], response: product_p80_m,
       trend: decreasing}
