"""Every stage of a study in order: what `dem-cal all` runs, as one function.

plan -> run -> screen (when a plan is a screening one) -> run the plans planned after it -> export
``results.csv`` -> fit -> calibrate -> verification with its sequential rounds -> material card ->
tables -> report.  A study with a material card and no factors verifies the card's rock: validate -> report.
Each stage resumes from the store, so calling it again after a stop redoes nothing finished.
"""
from __future__ import annotations

from typing import Callable

from dem_cal.errors import StageOrderError
from dem_cal.study import Study, is_screening

Show = Callable[[str, object], None]  # (stage, its result) after each stage; for a skipped screening its error


def all_stages(study: Study, show: Show | None = None, on_event=None) -> dict[str, object]:
    """Run every stage of ``study``; return each stage's last result by name.

    ``on_event`` gets the batches' events (``batch.run``).  Failed runs do not stop it (the surrogates
    are fitted on the runs that finished); a screening that cannot be judged stops it only when a plan
    takes its factors from the screening."""
    from dem_cal import analysis, batch, calibration, cards, planning, report, results, tables

    show = show or (lambda stage, result: None)
    out: dict[str, object] = {}

    def stage(name: str, fn, *args, **kwargs):
        out[name] = fn(*args, **kwargs)
        show(name, out[name])
        return out[name]

    if not study.factors:
        stage("validate", calibration.sequential_validate, study, 0, on_event=on_event)
        stage("tables", tables.tabulate, study)
        stage("report", report.report, study)
        return out
    stage("plan", planning.plan, study)
    stage("run", batch.run, study, on_event=on_event)
    if any(is_screening(p) for p in study.plans):
        needed = any(p.get("factors_from") for p in study.plans)
        try:
            stage("screen", analysis.screen, study)
        except StageOrderError as exc:
            if needed:
                raise
            show("screen_skipped", exc)
        if needed:
            stage("plan", planning.plan, study)
            stage("run", batch.run, study, on_event=on_event)
    stage("export", results.export, study, study.study_dir / "results.csv")
    stage("fit", analysis.fit, study)
    if study.targets:
        stage("calibrate", calibration.calibrate, study)
        stage("validate", calibration.sequential_validate, study, study.calibration["budget"], on_event=on_event)
        stage("card", cards.write_card, study, study.calibration["verify"][0])
    stage("tables", tables.tabulate, study)
    stage("report", report.report, study)
    return out
