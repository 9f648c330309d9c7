"""Stages ``status`` and ``export``: read the store, never write it."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dem_cal.study import Study

if TYPE_CHECKING:
    import pandas as pd


@dataclass
class Status:
    """Counts of runs by state and one record per job (``rows``, plain Python: ``status`` answers without
    loading pandas; ``table`` is the same as a DataFrame)."""
    counts: dict[str, int]
    rows: list[dict]

    @property
    def table(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame.from_records(self.rows)


def results_records(study: Study) -> list[dict]:
    """One record per job: plan, point, condition, replicate, run id, status, factors (coded and SI), responses."""
    with study.store() as store:
        rows = store.jobs_table()
    factors = [f.name for f in study.factors]
    records = []
    for r in rows:
        rec = {"plan": r["plan"], "point": r["point"], "point_kind": r["kind"], "condition": r["condition"],
               "replicate": r["replicate"], "seed": r["seed"], "run_id": r["run_id"], "status": r["status"],
               "failure_class": r["failure_class"], "attempts": r["attempts"], "wall_time_s": r["wall_time_s"]}
        rec.update({f"coded_{f}": r["coded"].get(f) for f in factors})
        rec.update({f: r["natural"].get(f) for f in factors})
        cond = next((c for c in study.conditions if c.name == r["condition"]), None)
        if cond:
            rec.update(cond.values)
        rec.update({resp: r["responses"].get(resp) for resp in study.responses})
        diag = r["diagnostics"]
        rec.update({"yade_version": diag.get("yade_version"), "threads": diag.get("threads"),
                    "stop_reason": diag.get("stop_reason")})
        records.append(rec)
    return records


def results_frame(study: Study) -> pd.DataFrame:
    """``results_records`` as a DataFrame."""
    import pandas as pd

    return pd.DataFrame.from_records(results_records(study))


def status(study: Study) -> Status:
    """Counts of runs by state and the table of jobs."""
    with study.store() as store:
        counts = store.counts()
    return Status(counts, results_records(study))


def export(study: Study, path: str | Path, fmt: str | None = None) -> Path:
    """Write design plus responses as CSV or Parquet (by ``fmt`` or the file suffix)."""
    path = Path(path)
    fmt = fmt or ("parquet" if path.suffix == ".parquet" else "csv")
    frame = results_frame(study)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "parquet":
        frame.to_parquet(path, index=False)
    elif fmt == "csv":
        frame.to_csv(path, index=False)
    else:
        raise ValueError(f"format must be 'csv' or 'parquet'. Got {fmt!r}.")
    return path
