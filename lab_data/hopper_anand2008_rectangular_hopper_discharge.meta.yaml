# Metadata for hopper_anand2008_rectangular_hopper_discharge.csv.
source: >-
  Anand A., Curtis J.S., Wassgren C.R., Hancock B.C., Ketterhagen W.R. (2008) Predicting discharge
  dynamics from a rectangular hopper using the discrete element method (DEM), Chem. Eng. Sci.
  63(24):5821-5830, doi:10.1016/j.ces.2008.08.015. Curve as digitised and shipped by the Lethe
  project (examples/dem/3d-rectangular-hopper/paper_data.csv); Lethe does not say whether the
  points are Anand's experiment or Anand's DEM.
format: wide (time_s, discharged_mass_g), one row per digitised point
units: {time_s: s from the start of discharge, discharged_mass_g: g (cumulative)}
set_up: >-
  flat-bottomed (90 deg) rectangular hopper, width 125.44 mm, slot outlet 25.09 mm, depth 5.6 mm
  periodic; 6,790 glass spheres d = 2.24 mm, rho = 2500 kg/m3, e_pp = 0.94, e_pw = 0.90, mu = 0.2
  (geometry from Lethe's hopper_structured_periodic.geo; Lethe's rolling friction 0.1786, E = 1 MPa)
derived: >-
  hopper_anand2008_summary.csv: the mass flow rate of this curve by dem-cal's own estimator
  (slope over 20-80 % of the final discharged mass: 81.5 g/s; over 10-90 %: 79.8 g/s).
replicates: none (one curve)
used_by: examples/flow_anand_hopper.yaml
