# Validation against the UBC pilot HPGR (Kumar 2014: D 0.75 m, b 0.22 m, Koppern, copper ore, feed
# F50 15.3 mm / F80 20.5 mm, 0.75 m/s, static gap 9 mm).  The four copper tests differ in the
# pressing force (825, 660, 495, 330 kN).  The study calibrates the rock-roll friction on the two
# extreme tests (CO1, CO4) and predicts the two in between (CO2, CO3, held out: run only at
# verification); the report shows predicted against measured gap, specific throughput constant
# and net specific energy.  Preload = the set pressing force, with a soft accumulator spring
# (2e6 N/m adds ~20 kN over a 10 mm opening).  Test fidelity (a 40 mm centre slice of 15 mm
# two-sphere rocks that do not break) run for 0.7 s, steady window from 0.4 s: at 0.5 s the gap
# was still opening in the stiffness sweep.
#   dem-cal all examples/hpgr_ubc_pilot.yaml
name: hpgr_ubc_pilot
description: Rock-roll friction from two UBC pilot HPGR tests; the other two predicted.
scene: hpgr
fidelity: test

fixed:
  roll_diameter_m: 0.75
  roll_width_m: 0.22
  roll_speed_m_s: 0.75
  start_gap_m: 0.009
  spring_stiffness_N_m: 2.0e+6
  density_kg_m3: 2800        # copper ore solids
  size_m: 0.015              # feed F50 15.3 mm
  max_time_s: 0.7
  steady_start_s: 0.4

conditions:
  - {name: CO1, preload_force_N: 8.25e+5}
  - {name: CO2, preload_force_N: 6.6e+5, holdout: true}
  - {name: CO3, preload_force_N: 4.95e+5, holdout: true}
  - {name: CO4, preload_force_N: 3.3e+5}

factors:
  - {name: friction_pw, low: 0.3, high: 1.0, unit: "-"}

responses: [working_gap_m, specific_throughput_kg_m3, specific_energy_J_kg, mass_flow_kg_s, throughput_t_h,
            flake_density_kg_m3, plug_flow_difference, pressing_force_N, power_W, peak_pressure_Pa]

plans:
  - {name: levels, design: full_factorial, levels: 4}

seed: 11
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
surrogate: {kind: polynomial, terms: quadratic, selection: backward, q2_threshold: 0.3}
calibration: {verify: [min_f1], replicates: 1}

# Delta: no replicates in the source; 10 % on the gap and the throughput constant, 15 % on the
# specific energy (the net energy subtracts an idle power measured apart).
targets:
  - {response: working_gap_m, file: ../lab_data/hpgr_kumar_2014_ubc_pilot_summary.csv, per_condition: test,
     column: operating_gap_mm, unit: mm, tolerance_kind: relative, tolerance: 0.10}
  - {response: specific_throughput_kg_m3, file: ../lab_data/hpgr_kumar_2014_ubc_pilot_summary.csv,
     per_condition: test, column: mdot_ts_hm3, unit: "t s/(h m^3)", tolerance_kind: relative, tolerance: 0.10}
  - {response: specific_energy_J_kg, file: ../lab_data/hpgr_kumar_2014_ubc_pilot_summary.csv, per_condition: test,
     column: specific_energy_net_kWh_t, unit: kWh/t, tolerance_kind: relative, tolerance: 0.15}
