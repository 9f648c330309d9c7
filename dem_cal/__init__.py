"""dem-cal: calibrate DEM models of rock comminution with batches of YADE runs.

The stages are plain functions taking a study first, callable without the CLI::

    import dem_cal
    study = dem_cal.load_study("examples/brazilian_granite.yaml")
    dem_cal.plan(study); dem_cal.run(study); dem_cal.export(study, "results.csv")
    dem_cal.screen(study); dem_cal.run(study); dem_cal.fit(study); dem_cal.calibrate(study)
    dem_cal.sequential_validate(study, budget=24); dem_cal.write_card(study); dem_cal.tabulate(study)
    dem_cal.write_report(study)
    dem_cal.all_stages(study)   # all of it, as `dem-cal all`
"""
import importlib

_API = {"run": "batch", "plan": "planning", "export": "results", "results_frame": "results", "status": "results",
        "STUDY_SCHEMA": "study", "load_study": "study", "try_scene": "trying", "screen": "analysis", "fit": "analysis",
        "calibrate": "calibration", "validate": "calibration", "sequential_validate": "calibration",
        "write_report": "report:report", "write_card": "cards", "all_stages": "pipeline",
        "tabulate": "tables"}  # "module:name": names differ

__all__ = sorted(_API)


def __getattr__(name: str):
    """The stage functions, imported on first use (PEP 562): ``import dem_cal.errors`` or ``dem-cal --help``
    does not pay for pandas, scikit-learn and the designs."""
    if name in _API:
        module, _, attr = _API[name].partition(":")
        return getattr(importlib.import_module(f"dem_cal.{module}"), attr or name)
    raise AttributeError(f"module 'dem_cal' has no attribute {name!r}")
