# HPGR stiffness sweep: the floating roll's spring stiffness at five levels (2e6-2e8 N/m, log
# spaced) at the UBC pilot machine's size (D 0.75 m, b 0.22 m, 0.75 m/s, static gap 9 mm) and a
# preload of 330 kN, on a 40 mm centre slice.  Expectation: a stiffer spring gives a smaller gap
# and a lower mass flow; the report says whether it holds, with the numbers.
#   dem-cal all examples/hpgr_stiffness_sweep.yaml
name: hpgr_stiffness_sweep
description: Spring stiffness of the floating roll at five levels; gap and mass flow against stiffness.
scene: hpgr
fidelity: test

factors:
  - {name: spring_stiffness_N_m, low: 2.0e+6, high: 2.0e+8, unit: N/m, log: true}

responses: [working_gap_m, working_gap_std_m, mass_flow_kg_s, throughput_t_h, specific_throughput_kg_m3,
            flake_density_kg_m3, plug_flow_difference, pressing_force_N, specific_pressing_force_Pa, power_W,
            specific_energy_J_kg, peak_pressure_Pa, peak_pressure_angle_rad, shear_reversal_angle_rad,
            steady_gap_time_s]

plans:
  - {name: sweep, design: full_factorial, levels: 5}

seed: 3
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
report:
  expectations:
    - {x: spring_stiffness_N_m, response: working_gap_m, trend: decreasing}
    - {x: spring_stiffness_N_m, response: mass_flow_kg_s, trend: decreasing}
