"""dem-cal: calibrate DEM models of rock comminution with batches of YADE runs.

The stages are plain functions taking a study first, callable without the CLI::

    import dem_cal
    study = dem_cal.load_study("examples/brazilian_granite.yaml")
    dem_cal.plan(study); dem_cal.run(study); dem_cal.export(study, "results.csv")
"""
from dem_cal.batch import run
from dem_cal.planning import plan
from dem_cal.results import export, results_frame, status
from dem_cal.study import STUDY_SCHEMA, load_study
from dem_cal.trying import try_scene

__all__ = ["STUDY_SCHEMA", "export", "load_study", "plan", "results_frame", "run", "status", "try_scene"]
