# Metadata for hpgr_kumar_2014_ubc_pilot_summary.csv.
source: >-
  Kumar A. (2014) Predicting HPGR performance and understanding rock particle behavior through
  DEM modelling. MASc thesis, University of British Columbia (open access, UBC cIRcle), Appendix A
  (HPGR experiment data) and Table 4-1: pilot HPGR at UBC, Koppern type, D = 0.750 m, W = 0.220 m,
  HEXADUR liner.
format: one row per test (IO1-IO6 iron ore, CO1-CO4 copper ore); NA = not in the source
units: {set_speed_m_s: m/s, set_speed_rpm: rpm, static_gap_mm: mm, set_hydraulic_pressure_bar: bar,
        set_pressing_force_kN: kN, set_specific_pressing_force_N_mm2: N/mm^2, test_time_s: s,
        actual_speed_m_s: m/s, operating_gap_mm: mm, actual_hydraulic_pressure_bar: bar,
        actual_pressing_force_kN: kN, actual_specific_pressing_force_N_mm2: N/mm^2, idle_power_kW: kW,
        power_kW: kW, specific_energy_total_kWh_t: kWh/t, specific_energy_net_kWh_t: kWh/t,
        throughput_t_h: t/h, mdot_ts_hm3: t s/(h m^3), flake_density_t_m3: t/m^3, flake_thickness_mm: mm,
        feed_moisture: "% (text)", "feed_F80_mm, feed_F50_mm, centre_/edge_/scaled_P80/P50_mm": mm,
        "feed_mass_kg, centre_mass_kg, edge_mass_kg": kg, edge_percent: "% (text)"}
specimens: >-
  10 tests, one run each (no replicates): the tolerance of a target has to be stated by the study.
  IO1-IO3 ran on feed scalped at 4 mm; CO4's gap is 20.01 mm in Appendix A and 21.01 mm in Table 5-1
  (the file keeps Appendix A).
used_by: examples/hpgr_ubc_pilot.yaml
