# Metadata for granite_gneiss_ucs_rae2020.csv.
source: >-
  Rae A.S.P., Kenkmann T., Padmanabha V., Poelchau M.H., Schaefer F. (2020), Dynamic compressive
  strength and fragmentation in felsic crystalline rocks; data also at doi:10.5281/zenodo.3987223
  (quasi-static uniaxial compression tests).
format: one row per specimen
units:
  sample_length_mm: mm
  sample_diameter_mm: mm
  ucs_MPa: MPa
  strain_rate_1_s: 1/s
  elastic_modulus_GPa: GPa
  poisson_ratio: "- (flags: * not measured, ** gauge rejected, *** acquisition error)"
specimen_geometry: cylinders of about 41 mm diameter, 74-105 mm long
replicates: 5 Malsburg granite ('Marlsburg' in the sheet) and 12 Maggia gneiss cores
summary: Malsburg granite E = 36.1 +- 1.5 GPa (n = 5), nu = 0.224 +- 0.035, density 2623 kg/m^3
used_by: examples/brazilian_granite.yaml (target apparent_young_modulus_Pa from the 5 granite cores)
