# Metadata for hpgr_torres_casali_2009_worked_example.csv.
source: >-
  Torres M., Casali A. (2009) A novel approach for the modelling of high-pressure grinding rolls.
  Minerals Engineering 22:1137-1146, doi:10.1016/j.mineng.2009.04.011, Appendix A 'Simulation example'.
format: one row per quantity (symbol, value, unit, input or output), values as printed (rounded)
units: in the file's unit column (m, bar, t/m3, m/s, deg, t/h, kN, kW, kWh/t)
specimens: a worked example of the model's equations, not a measurement
used_by: tests/test_hpgr.py (plug-flow relation and hpgr_machine.torres_casali)
