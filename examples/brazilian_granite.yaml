# Brazilian tensile test of a bonded-particle granite disc, calibrated against
# Lac du Bonnet granite (tensile strength) and Malsburg granite (Young's modulus):
# a definitive screening of 4 factors, a CCD on the active ones (screening runs reused), calibration,
# verification on 4 seeds, sequential rounds while not congruent, report.
#   dem-cal all examples/brazilian_granite.yaml
name: brazilian_granite
description: Screen four BPM micro-parameters (definitive screening), then a face-centred CCD on the active ones, calibrate, verify on four seeds.
scene: brazilian
fidelity: default

fixed:
  specimens: 1                 # one thin disc a run (~35 s; seed CV of sigma_t 14 %); the default level's series of
                               # two 37.5 mm discs scatters 4.6 % at ~5x the cost (docs/benchmarks/seed_scatter.md)
  density_kg_m3: 2623          # Malsburg granite, Rae et al. (2020)
  stiffness_ratio: 0.3         # ks/kn of the bonds
  assumed_poisson_ratio: 0.22  # Malsburg granite, Rae et al. (2020)

factors:
  - {name: bond_tensile_strength_Pa, low: 1.0e+7, high: 3.0e+7,  unit: Pa, log: true}
  - {name: bond_shear_strength_Pa,   low: 2.5e+7, high: 8.0e+7,  unit: Pa, log: true}
  - {name: young_modulus_Pa,         low: 4.5e+10, high: 1.1e+11, unit: Pa, log: true}
  - {name: friction_coefficient,     low: 0.42,   high: 0.84,    unit: "-"}   # post-break friction: the screen should drop it

conditions:
  - {name: D50_t20, diameter_m: 0.05, thickness_m: 0.02, loading_rate_m_s: 0.05}

responses: [tensile_strength_Pa, apparent_young_modulus_Pa, stiffness_N_m, peak_force_N, broken_bond_fraction]

plans:
  - {name: screen, design: definitive_screening}   # 9 runs at three levels, 4 error dof
  - {name: rsm, design: central_composite, factors_from: screen, face: faced, center: 1}

replicates: 1
seed: 7
design_seeds: 4                # the design points spread over the four packings the verification runs (seeds 7-10):
                               # the surrogates see the seed scatter as noise, not one packing's bias

executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 900, retries: 1}

screening: {plan: screen, level: 0.95, min_active: 2}

surrogate: {kind: polynomial, terms: screening, selection: backward, q2_threshold: 0.5}

calibration:
  # the thesis's second objective: f2 = w2 * normalised wall time + (1 - w2) * broken-bond fraction
  second_objective: {w2: [0.25, 0.5, 0.75]}
  verify: [max_probability]    # the point most likely to verify congruent, given the seed scatter
  replicates: 4                # one disc scatters ~14 % in sigma_t: the mean of four, ~7 %, against a 10 % Delta
  budget: 6                    # while not congruent, one sequential round: 2 design points + 4 verification runs

targets:
  - response: tensile_strength_Pa
    file: ../lab_data/granite_tensile_strength_summary.csv
    column: value
    where: {rock: Lac du Bonnet granite, property: average Brazilian tensile strength BTS0}
    unit: MPa
    tolerance: 0.1
    tolerance_kind: relative
  - response: apparent_young_modulus_Pa
    file: ../lab_data/granite_gneiss_ucs_rae2020.csv
    column: elastic_modulus_GPa
    where: {lithology: Marlsburg Granite}
    unit: GPa
    tolerance_kind: replicates
