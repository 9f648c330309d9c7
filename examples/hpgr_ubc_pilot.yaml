# Validation against the UBC pilot HPGR (Kumar 2014: D 0.75 m, b 0.22 m, Koppern, copper ore, feed
# F50 15.3 mm / F80 20.5 mm, 0.75 m/s, static gap 9 mm).  The four copper tests differ in the
# pressing force (825, 660, 495, 330 kN).  The study calibrates the contact yield stress of the
# conical damage model (the rocks' stand-in for breakage: above it a contact's asperity crushes and
# the bed compacts) on the two extreme tests (CO1, CO4) and predicts the two in between (CO2, CO3,
# held out: run only at verification) on the gap and the net specific energy; the specific throughput
# constant, which the yield stress does not move, is a check only (calibrate: false), predicted at
# every test; the report shows predicted against measured gap, throughput constant and energy.  Preload = the set pressing force, with a soft
# accumulator spring (2e6 N/m adds ~20 kN over a 10 mm opening).  Test fidelity (a 40 mm centre
# slice of 15 mm two-sphere rocks) run for 0.6 s, steady window from 0.35 s (trial runs at 825 kN
# reached a steady gap after 0.23-0.29 s).  A first version calibrated the rock-roll friction of
# elastic rocks: the Q^2 gate stopped it (the friction moved nothing beyond the scatter).
#   dem-cal all examples/hpgr_ubc_pilot.yaml
name: hpgr_ubc_pilot
description: Contact yield stress from two UBC pilot HPGR tests; the other two predicted.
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
  contact_model: conical_damage
  max_time_s: 0.6
  steady_start_s: 0.35

conditions:
  - {name: CO1, preload_force_N: 8.25e+5}
  - {name: CO2, preload_force_N: 6.6e+5, holdout: true}
  - {name: CO3, preload_force_N: 4.95e+5, holdout: true}
  - {name: CO4, preload_force_N: 3.3e+5}

factors:
  - {name: contact_yield_stress_Pa, low: 2.5e+8, high: 7.0e+8, unit: Pa, log: true}

responses: [working_gap_m, specific_throughput_kg_m3, specific_energy_J_kg, mass_flow_kg_s, throughput_t_h,
            flake_density_kg_m3, plug_flow_difference, pressing_force_N, power_W, peak_pressure_Pa]

plans:
  - {name: levels, design: full_factorial, levels: 5}

seed: 11
replicates: 2      # two seeds per level: one run per level scatters as much as the factor moves the responses
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 3600, retries: 0}
surrogate: {kind: polynomial, terms: quadratic, selection: backward, q2_threshold: 0.3}
calibration: {verify: [min_f1], replicates: 1}

# Delta: no replicates in the source; 10 % on the gap and the throughput constant, 15 % on the
# specific energy (the net energy subtracts an idle power measured apart).
targets:
  - {response: working_gap_m, file: ../lab_data/hpgr_kumar_2014_ubc_pilot_summary.csv, per_condition: test,
     column: operating_gap_mm, unit: mm, tolerance_kind: relative, tolerance: 0.10}
  - {response: specific_throughput_kg_m3, file: ../lab_data/hpgr_kumar_2014_ubc_pilot_summary.csv,
     per_condition: test, column: mdot_ts_hm3, unit: "t s/(h m^3)", tolerance_kind: relative, tolerance: 0.10,
     calibrate: false}   # the yield stress does not move it (110-150 over the range): predicted, not fitted
  - {response: specific_energy_J_kg, file: ../lab_data/hpgr_kumar_2014_ubc_pilot_summary.csv, per_condition: test,
     column: specific_energy_net_kWh_t, unit: kWh/t, tolerance_kind: relative, tolerance: 0.15}
