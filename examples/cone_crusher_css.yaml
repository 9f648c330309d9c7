# Cone crusher section: two close side settings (8 and 12 mm; throw 6 mm, 8 Hz, new liners).  The
# smaller CSS should give the finer product and pass less.  Test fidelity (30 degree sector) run for
# 0.8 s, the product read over the four eccentric cycles after 0.3 s (the dense first fill stands by
# 0.1 s, a rock's residence time is ~0.2-0.5 s); three seeds per CSS, as one seed's scatter is of the
# effect's size: the report gives each mean with its standard error.
#   dem-cal all examples/cone_crusher_css.yaml
name: cone_crusher_css
description: Product size, capacity and power at two close side settings.
scene: cone_crusher
fidelity: test
fixed:
  max_time_s: 0.8
  steady_start_s: 0.3

factors:
  - {name: css_m, low: 0.008, high: 0.012, unit: m}

responses: [product_p50_m, product_p80_m, product_passing_css, mass_flow_kg_s, throughput_t_h, power_W,
            specific_energy_J_kg, bond_breakage_rate_1_s, css_measured_m, oss_measured_m, residence_time_s,
            broken_bond_fraction, mass_flow_se_kg_s]

plans:
  - {name: two, design: full_factorial, levels: 2}

seed: 5
replicates: 3   # seeds 5, 6, 7
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
report:
  expectations:
    - {x: css_m, response: product_p50_m, trend: increasing}
    - {x: css_m, response: product_p80_m, trend: increasing}
    - {x: css_m, response: mass_flow_kg_s, trend: increasing}
