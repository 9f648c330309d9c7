# One bonded-particle granite on four lab numbers at once: a Brazilian disc and a UCS cylinder share
# the bond micro-parameters (conditions that name their scene), calibrated on
#   - the Brazilian tensile strength of Lac du Bonnet granite (8.8 MPa, summary value), and
#   - the UCS, Young's modulus and Poisson's ratio of Malsburg granite cores (Rae et al. 2020,
#     5 cores; Delta = 2 standard deviations of the cores).
# The two granites differ: Lac du Bonnet is the only granite here with a Brazilian strength, Malsburg
# the only one with UCS, E and nu per core. The calibrated rock is a granite-like rock that meets
# both, not either granite (docs/validation/granite_bpm.md).
#   dem-cal all examples/granite_bpm.yaml
name: granite_bpm
description: A CCD over four bond micro-parameters on a Brazilian disc and a UCS cylinder, calibrated on BTS, UCS, E and nu, verified on three seeds.
scene: brazilian
fidelity: default   # a series of two 50 x 37.5 mm discs (CV of sigma_t ~5 % over seeds) and one 30 x 60 mm cylinder

fixed:
  density_kg_m3: 2623           # Malsburg granite, Rae et al. (2020)
  assumed_poisson_ratio: 0.22   # the disc's apparent modulus (not calibrated on here)
  bond_model: jcfpm             # the specimens' default bond model (docs/bond_models.md)
  stiffness_ratio: 0.3          # nu of the specimen is within its band at 0.3 (docs/validation/granite_bpm.md)

factors:
  - {name: bond_tensile_strength_Pa, low: 5.0e+6, high: 2.5e+7, unit: Pa, log: true}
  - {name: bond_shear_strength_Pa,   low: 4.0e+7, high: 2.0e+8, unit: Pa, log: true}
  - {name: young_modulus_Pa,         low: 4.0e+10, high: 1.2e+11, unit: Pa, log: true}
  - {name: interaction_range,        low: 1.2,    high: 1.5,    unit: "-"}   # bonds per sphere: UCS/BTS

conditions:
  - {name: disc}                     # the Brazilian scene's default disc series
  - {name: cylinder, scene: ucs}     # the UCS scene's default cylinder

responses: [tensile_strength_Pa, ucs_Pa, specimen_young_modulus_Pa, specimen_poisson_ratio, broken_bond_fraction]

plans:
  - {name: rsm, design: central_composite, face: faced, center: 2}   # 26 points, each on both specimens

seed: 7
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 1800, retries: 1}
surrogate: {kind: polynomial, terms: quadratic, selection: backward, q2_threshold: 0.5}
calibration:
  verify: [max_probability]          # the point most likely to verify congruent (docs/robust_pick.md)
  replicates: 3                      # verified on the mean of seeds 7, 8 and 9

targets:
  - response: tensile_strength_Pa
    condition: disc
    file: ../lab_data/granite_tensile_strength_summary.csv
    column: value
    where: {rock: Lac du Bonnet granite, property: average Brazilian tensile strength BTS0}
    unit: MPa
    tolerance: 0.1
    tolerance_kind: relative
  - response: ucs_Pa
    condition: cylinder
    file: ../lab_data/granite_gneiss_ucs_rae2020.csv
    column: ucs_MPa
    where: {lithology: Marlsburg Granite}
    unit: MPa
    tolerance_kind: replicates
  - response: specimen_young_modulus_Pa
    condition: cylinder
    file: ../lab_data/granite_gneiss_ucs_rae2020.csv
    column: elastic_modulus_GPa
    where: {lithology: Marlsburg Granite}
    unit: GPa
    tolerance_kind: replicates
  - response: specimen_poisson_ratio   # checked at verification, not calibrated on: nu hardly moves over these
    condition: cylinder                # factors (0.18-0.24 over the CCD, Q^2 0.09; stiffness_ratio is fixed)
    calibrate: false
    file: ../lab_data/granite_gneiss_ucs_rae2020.csv
    column: poisson_ratio
    where: {lithology: Marlsburg Granite}
    tolerance_kind: replicates
