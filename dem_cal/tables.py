"""Stage ``tabulate``: the scene tables a study's ``report`` section asks for, from its runs, stored.

Beverloo's C and k per design point over an outlet sweep, the size effect of a break force (lab
and simulated strength), and the face-validity expectations (does a response move the expected
way with a parameter).  The formulas live in ``dem_cal.correlations``; the report draws these
tables from the store (the ``tables`` analysis) and computes nothing.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from dem_cal.analysis import VALIDATE_PLAN
from dem_cal.calibration import target_delta
from dem_cal.correlations import beverloo_fit, point_load_strength
from dem_cal.results import results_frame
from dem_cal.study import Study

def tabulate(study: Study) -> dict[str, list[dict]]:
    """Every table the study's ``report`` section asks for, as records; stored as the ``tables`` analysis."""
    frame = results_frame(study)
    wanted = study.raw.get("report") or {}
    builders = {"beverloo": beverloo_table, "size_effect": size_effect_table, "expectations": expectation_table}
    out = {key: build(study, frame).to_dict(orient="records") for key, build in builders.items() if wanted.get(key)}
    with study.store() as store:
        store.save_analysis("tables", out)
    return out


def beverloo_table(study: Study, frame: pd.DataFrame) -> pd.DataFrame:
    """C and k of Beverloo's law fitted per design point over the study's outlet-size conditions; the
    ``_``-columns hold the points and the fitted curve the report draws."""
    spec = study.raw["report"]["beverloo"]
    if frame.empty:
        return pd.DataFrame()
    ok = frame[(frame.status == "ok") & ~frame.plan.str.startswith("@")]
    rows = []
    for (plan, point), g in ok.groupby(["plan", "point"]):
        first = g.iloc[0]
        params = {**study.scene.defaults(study.fidelity), **study.fixed,
                  **{f.name: first[f.name] for f in study.factors}}
        outlet = g[spec["outlet"]] if spec["outlet"] in g else pd.Series([params[spec["outlet"]]] * len(g))
        depth = params.get(spec["depth"]) if spec.get("depth") else None
        rho_b = float(g[spec["bulk_density"]].astype(float).mean())
        try:
            fit = beverloo_fit(outlet.to_numpy(float), g[spec["response"]].to_numpy(float), rho_b,
                               float(params[spec["particle_size"]]), depth)
        except (ValueError, RuntimeError) as exc:
            rows.append({"plan": plan, "point": point, "note": str(exc)})
            continue
        x = outlet.to_numpy(float)
        curve = np.linspace(x.min(), x.max(), 50)
        rows.append({"plan": plan, "point": point, **{f.name: first[f.name] for f in study.factors},
                     "outlets": len(set(outlet)), "bulk density kg/m^3": rho_b, "C": fit.C, "C se": fit.C_se,
                     "k": fit.k, "k se": fit.k_se, "exponent": fit.exponent, "RMSE kg/s": fit.rmse_kg_s,
                     "_outlet_m": x.tolist(), "_mass_flow_kg_s": g[spec["response"]].to_numpy(float).tolist(),
                     "_curve_outlet_m": curve.tolist(),
                     "_curve_kg_s": fit.predict(curve, rho_b, float(params[spec["particle_size"]]), depth).tolist()})
    return pd.DataFrame(rows)


def size_effect_table(study: Study, frame: pd.DataFrame) -> pd.DataFrame:
    """Per condition: its size, the lab target +- Delta, and the design and verification runs' mean response.

    Strength is 2.8 F / (pi d^2) with d the condition's size (Hiramatsu & Oka 1966), for lab and
    simulation alike.
    """
    spec = study.raw["report"]["size_effect"]
    defaults = {**study.scene.defaults(study.fidelity), **study.fixed}
    ok = frame[frame.status == "ok"] if len(frame) else frame
    rows = []
    for cond in study.conditions:
        size = float(cond.values.get(spec["size"], defaults[spec["size"]]))
        row = {"condition": cond.name, "size m": size}
        target = next((t for t in study.targets if t.response == spec["response"] and t.condition == cond.name), None)
        if target is not None:
            row.update({"lab": float(np.mean(target.values_si)), "Delta": target_delta(target)})
        for label, sel in (("design runs", ~ok.plan.str.startswith("@")), ("verification", ok.plan == VALIDATE_PLAN)):
            values = ok[sel & (ok.condition == cond.name)][spec["response"]].astype(float) if len(ok) else []
            row[f"{label} mean"] = float(np.mean(values)) if len(values) else float("nan")
            row[f"{label} n"] = len(values)
        for key in ("lab", "verification mean"):
            if key in row:
                row[f"{key.split()[0]} strength Pa"] = float(point_load_strength(row[key], size))
        row["strength per N Pa"] = float(point_load_strength(1.0, size))
        rows.append(row)
    return pd.DataFrame(rows)


def expectation_table(study: Study, frame: pd.DataFrame) -> pd.DataFrame:
    """Each expectation: the response's mean at every value of the parameter (finished design runs) with its
    standard error over the runs there (sd/sqrt(n), seeds as replicates), whether it moves the expected way at
    every step (holds), mostly (Spearman's rho of the means beyond +-0.8 the right way) or not, and how many
    steps between neighbouring values differ by more than twice the standard error of the difference (a step
    within that is noise, whichever way it goes)."""
    from scipy.stats import spearmanr

    rows = []
    ok = frame[(frame.status == "ok") & ~frame.plan.str.startswith("@")] if len(frame) else frame
    for spec in study.raw["report"]["expectations"]:
        x, response = spec["x"], spec["response"]
        values = (ok.groupby(x)[response].apply(lambda v: v.astype(float).dropna().to_numpy()) if len(ok)
                  else pd.Series(dtype=object))
        order = spec.get("order") or sorted(values.index)
        levels = [v for v in order if v in values.index and ("above" not in spec or v >= spec["above"] - 1e-12)]
        y = np.array([values[v].mean() if len(values[v]) else np.nan for v in levels])
        se = np.array([values[v].std(ddof=1) / np.sqrt(len(values[v])) if len(values[v]) > 1 else np.nan
                       for v in levels])
        sign = 1 if spec["trend"] == "increasing" else -1
        steps = np.sign(np.diff(y)) * sign
        resolved = np.abs(np.diff(y)) > 2 * np.sqrt(se[1:] ** 2 + se[:-1] ** 2)  # nan SE: not resolved
        if len(y) < 2 or not np.all(np.isfinite(y)):
            verdict, rho = "not enough runs", float("nan")
        else:
            rho = float(spearmanr(np.arange(len(y)), y)[0]) if len(y) > 2 else float(np.sign(y[1] - y[0]))
            verdict = "holds" if np.all(steps > 0) else "mostly" if sign * rho >= 0.8 - 1e-9 else "does not hold"
        where = f" above {spec['above']:g}" if "above" in spec else ""
        label = [f"{x}={v:g}" if not isinstance(v, str) else f"{x}={v}" for v in levels]
        rows.append({"expectation": f"{response} {spec['trend']} with {x}{where}", "verdict": verdict,
                     "Spearman rho": rho,
                     "steps beyond 2 SE": f"{int(resolved.sum())} of {len(resolved)}" if len(y) > 1 else "-",
                     **dict(zip(label, y)), **{f"SE {c}": e for c, e in zip(label, se)}})
    table = pd.DataFrame(rows)
    fixed = ["expectation", "verdict", "Spearman rho", "steps beyond 2 SE"]
    seen = [c for c in table.columns if c not in fixed]  # "x=value" columns, as they first appear

    def place(column: str) -> tuple:
        name, value = column.split("=", 1)
        first = next(k for k, c in enumerate(seen) if c.split("=", 1)[0] == name)
        try:
            return first, float(value), 0
        except ValueError:  # a choice or file: as the expectations list it
            return first, float("inf"), seen.index(column)

    return table[[c for c in fixed if c in table.columns] + sorted(seen, key=place)]
