# Metadata for hpgr_kumar_2014_single_particle_compression.csv.
source: >-
  Kumar A. (2014) Predicting HPGR performance and understanding rock particle behavior through
  DEM modelling. MASc thesis, University of British Columbia (open access, UBC cIRcle),
  Appendix B: single-particle compression tests on an MTS press, force at first breakage of
  individual rocks. Row numbers kept as printed.
format: long, one row per rock (ore, size class bounds, particle number, force, mass)
units: {size_lower_mm: mm (sieve), size_upper_mm: mm (sieve), break_force_N: N, mass_g: g}
specimens: 280 rocks, iron ore and copper ore, 6 size classes each from 9.5-11.2 to 25.4-32 mm
derived: >-
  kumar2014_single_particle_summary.csv, by lab_data/summarise_kumar2014.py: per class the
  median break force with its bootstrap standard error, the sd of ln(force) with its standard
  error, the median mass and the median strength 2.8 F50/(pi d^2), d = geometric mean of the bounds.
used_by: examples/single_particle_kumar.yaml (through the summary)
