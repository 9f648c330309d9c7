# Cone crusher section: eccentric speed sweep on the shipped laboratory chamber (CSS 10 mm, throw
# 6 mm, new liners), choke-fed with 24 mm rocks that become bonded meta-particles on entering the
# damage domain (position-triggered replacement).  Face validity from the analytical cone crusher
# model (Evertsson 2000): above a certain speed the capacity falls as the speed rises (the rocks fall
# a shorter way per stroke), and the number of compressions a rock sees on its way rises.  The report
# says whether each holds, with the numbers, each speed's mean with its standard error over three seeds,
# and how many steps between neighbouring speeds exceed twice their error.  Test fidelity (30 degree
# sector), 0.75 s simulated with the steady window from 0.25 s: four eccentric cycles at 8 Hz, eight at 16.
#   dem-cal all examples/cone_crusher_speed_sweep.yaml
name: cone_crusher_speed_sweep
description: Capacity, compressions, product and power against the eccentric speed, three seeds a speed.
scene: cone_crusher
fidelity: test
fixed:
  max_time_s: 0.75
  steady_start_s: 0.25

factors:
  - {name: eccentric_frequency_Hz, low: 8.0, high: 16.0, unit: Hz}   # 480-960 rpm

responses: [mass_flow_kg_s, throughput_t_h, compressions_per_rock, residence_time_s, product_p50_m, product_p80_m,
            power_W, specific_energy_J_kg, mantle_vertical_force_N, hydroset_pressure_Pa, pressure_frequency_Hz,
            bond_breakage_rate_1_s, compression_level_m, mass_in_chamber_kg, mass_flow_se_kg_s, power_se_W]

plans:
  - {name: speeds, design: full_factorial, levels: 5}   # 8, 10, 12, 14, 16 Hz

seed: 5
replicates: 3   # seeds 5, 6, 7 at every speed
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
report:
  expectations:
    - {x: eccentric_frequency_Hz, response: mass_flow_kg_s, trend: decreasing, above: 10.0}
    - {x: eccentric_frequency_Hz, response: compressions_per_rock, trend: increasing}
    - {x: eccentric_frequency_Hz, response: product_p80_m, trend: decreasing}   # more strokes, a finer product
    - {x: eccentric_frequency_Hz, response: pressure_frequency_Hz, trend: increasing}
