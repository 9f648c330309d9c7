# Single-particle compression of copper ore (Kumar 2014, UBC; 30 rocks per size class, force at
# first breakage; lab_data/kumar2014_single_particle_summary.csv from the per-rock file).
# Calibrates the bond tensile strength, its scatter between bonds and the contact modulus so that
# the median break force matches the lab in two size classes at once.
# Each design point crushes six generated rocks per size class; the responses are statistics
# over them.  The rocks are bonded with the moment-carrying bond (docs/bond_models.md), the
# model that lets a rock split into fragments.  Coarse resolution (1 mm fraction spheres: ~60 in a 10 mm rock, ~300 in a 17 mm
# one): calibrate at the resolution you will use.
#   dem-cal all examples/single_particle_kumar.yaml
name: single_particle_kumar
description: Bond strength, its scatter and the contact modulus from Kumar's copper-ore break forces in two size classes.
scene: single_particle
fidelity: test

fixed:
  bond_model: moment
  rocks: 6
  sphere_radius_m: 0.001
  cell_spheres: 300
  density_kg_m3: 2700            # copper ore
  bond_strength_distribution: weibull
  post_break_strain: 0.01        # only the first breakage is compared: stop soon after it
  loading_rate_m_s: 0.2          # break forces within 0.6 % of 0.05 m/s (docs/scenes/single_particle.md, quasi-static check)

conditions:
  - {name: cu_9.5-11.2, size_m: 0.010315}   # sieve size: geometric mean of the class bounds
  - {name: cu_16-19, size_m: 0.017436}

factors:
  - {name: bond_tensile_strength_Pa, low: 1.0e+7, high: 6.0e+7, unit: Pa, log: true}
  - {name: bond_strength_cv,         low: 0.1,   high: 0.9,   unit: "-"}
  - {name: young_modulus_Pa,         low: 5.0e+9, high: 4.0e+10, unit: Pa, log: true}

responses: [median_break_force_N, break_force_log_std, median_strength_Pa, median_break_energy_J,
            broken_bond_fraction]

plans:
  - {name: rsm, design: box_behnken, center: 2}

seed: 7
design_seeds: 4                # the design points spread over the four sets of rocks the verification runs (seeds
                               # 7-10): a run is a draw of six rocks, and the surrogates see that scatter as noise
executor: {kind: local, jobs: 2, threads_per_job: 1, timeout_s: 1800, retries: 1}
surrogate: {kind: polynomial, terms: quadratic, selection: backward, q2_threshold: 0.3}
calibration:
  verify: [max_probability]    # the point most likely to verify congruent, given the scatter between draws of rocks
  replicates: 4                # verified on the mean of four draws of six rocks per size class
  budget: 12                   # while not congruent, one sequential round: 2 points x 2 classes + 8 verification runs
report: {size_effect: {size: size_m, response: median_break_force_N}}

targets:
  - {response: median_break_force_N, file: ../lab_data/kumar2014_single_particle_summary.csv,
     per_condition: size_class, column: median_break_force_N, scatter_column: median_break_force_se_N, unit: N}
  # No target on the scatter (break_force_log_std): with the rocks laid on their most stable face the
  # sd of ln F over six rocks is sampling noise in both classes (surrogate Q^2 -0.16 at 16-19 mm and
  # 0.29 at 9.5-11.2 mm, below the 0.3 gate; docs/validation/single_particle_kumar.md), so the two
  # medians are calibrated and bond_strength_cv is left for the identifiability report to judge.
