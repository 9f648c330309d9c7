# Metadata for kumar2014_single_particle_summary.csv (derived, not measured directly).
source: >-
  Computed by lab_data/summarise_kumar2014.py from hpgr_kumar_2014_single_particle_compression.csv
  (Kumar 2014, UBC MASc thesis, Appendix B).
format: wide, one row per ore and size class (size_class = cu_/fe_ + class bounds in mm)
units:
  sieve_size_m: m (geometric mean of the class bounds; the single-particle scene's size_m)
  median_break_force_N: N;  median_break_force_se_N: N (bootstrap standard error, 4000 resamples, seed 0)
  break_force_log_std: "- (sample sd of ln F)";  break_force_log_std_se: "- (s / sqrt(2 (n - 1)))"
  median_mass_g: g;  median_strength_MPa: MPa (2.8 F50 / (pi d^2), Hiramatsu & Oka 1966)
replicates: n rocks per class (column n: 5 to 30)
used_by: examples/single_particle_kumar.yaml (targets with per_condition size_class, Delta = 2 standard errors)
