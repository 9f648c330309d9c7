# Metadata for granite_tensile_strength_summary.csv.
source: >-
  Abstract of a Rock Mechanics and Rock Engineering article on a UDEC grain-based model of
  Lac du Bonnet granite, doi:10.1007/s00603-019-01946-x (laboratory averages quoted there);
  Wausau granite UCS from Contreras Inga, Walton & Holley (2021), Sustainability 13(14):7889,
  doi:10.3390/su13147889.
format: long (rock, property, value, unit, note); the unit of each row is in column `unit`
units: {value: per row, see column unit (MPa, mm or -)}
specimen_geometry: not stated in the abstracts
replicates: none (laboratory averages only; no per-specimen Brazilian data were found)
used_by: examples/brazilian_granite.yaml (target tensile_strength_Pa = 8.8 MPa, Lac du Bonnet BTS0)
