# Metadata for hpgr_kumar_2014_ubc_psd.csv.
source: >-
  Kumar A. (2014) MASc thesis, University of British Columbia, Appendix A: particle size
  distributions of feed and products (centre, edge) of the pilot HPGR tests.
format: as in the file's header line
specimens: the tests of hpgr_kumar_2014_ubc_pilot_summary.csv
used_by: not yet by a study (the HPGR scene's rocks do not break by default; see the README)
