"""Stages ``screen`` and ``fit``: effects and surrogates from the finished runs in the store.

``screen`` analyses the screening plan per response and condition: main
effects and two-factor interactions, significance by regression t-tests
(ANOVA) when the design leaves degrees of freedom for error, otherwise by
Lenth's pseudo standard error (saturated designs).  ``fit`` builds one
surrogate per response and condition from every finished run of the study's
plans, in coded units, with its quality numbers.  Both store their results;
later stages rebuild the same surrogates deterministically with
:func:`build_surrogate`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats
from sklearn.exceptions import ConvergenceWarning

from doe.screening import interaction_effects, lenth, main_effects
from dem_cal.errors import StageOrderError
from dem_cal.results import results_frame
from dem_cal.study import Study, is_screening
from surrogates import TRANSFORMS, PolynomialSurface, kriging, quality, standard_terms

WALL_TIME = "wall_time_s"
MIN_ANOVA_DOF = 3  # below this, t-tests have too little power: Lenth's method instead



VALIDATE_PLAN = "@validate"


def finished_runs(study: Study, plans: list[str] | None = None) -> pd.DataFrame:
    """Jobs whose run finished ok, one row per job (design in coded and SI units, responses).

    Without ``plans``: every plan but the verification runs, which judge the surrogates and
    must not feed them (the sequential rounds ``@round*`` do feed them).  A run shared by two
    plans (a foldover holds its base) counts once.
    """
    frame = results_frame(study)
    if frame.empty:
        return frame
    frame = frame[frame.status == "ok"]
    frame = frame[frame.plan.isin(plans)] if plans is not None else frame[frame.plan != VALIDATE_PLAN]
    return frame.drop_duplicates("run_id")


def coded_columns(study: Study, names: list[str]) -> list[str]:
    return [f"coded_{n}" for n in names]


def _screen_plan(study: Study) -> dict:
    name = study.screening.get("plan")
    if name:
        return study.plan(name)
    for plan in study.plans:
        if is_screening(plan):
            return plan
    raise StageOrderError(f"{study.path}: screening needs a two-level plan (plackett_burman, fractional_factorial, "
                          f"full_factorial or foldover) or a definitive_screening one; the study has "
                          f"{[p['design'] for p in study.plans]}.")


def screen(study: Study) -> dict:
    """Effects and active factors per response; stored as the ``screen`` analysis."""
    plan = _screen_plan(study)
    factors = plan["factors"]
    frame = finished_runs(study, plans=[plan["name"]])
    if frame.empty:
        raise StageOrderError(f"{study.path}: no finished run of plan {plan['name']!r}: `dem-cal run` first.")
    level = study.screening["level"]
    results: dict = {}
    active_union: set[str] = set()
    scores: dict[str, float] = {}
    for response in study.responses:
        per_condition = {}
        active: set[str] = set()
        for condition, rows in frame.groupby("condition"):
            if not study.measures(condition, response):
                continue
            rows = rows[np.isfinite(rows[response].astype(float))]
            X = rows[coded_columns(study, factors)].to_numpy(float)
            y = rows[response].to_numpy(float)
            if len(y) < 3:
                continue
            effects = main_effects(X, y)
            dof = len(y) - len(factors) - 1
            if dof >= MIN_ANOVA_DOF:  # an error estimate exists: t-tests of the linear model (ANOVA)
                model = PolynomialSurface("linear", factor_names=factors).fit(X, y)
                p_values = model.p_values_[1:]
                flags = p_values < 1 - level
                method = "anova"
                strength = -np.log(np.clip(p_values, 1e-300, 1.0))
                extra = {"p_values": p_values.tolist(), "dof_error": dof,
                         "standardized": (model.coef_[1:] / model.stderr_[1:]).tolist(),
                         "critical": float(stats.t.ppf(1 - (1 - level) / 2, dof))}
            elif len(factors) < 3:
                raise StageOrderError(f"{study.path}: screening {len(factors)} factor(s) with {len(y)} runs leaves no "
                                      f"error estimate, and Lenth's method needs 3 or more factors: add replicates "
                                      f"or centre points to plan {plan['name']!r}, or do not screen.")
            else:
                lr = lenth(effects, level=level)
                flags = lr.active
                method = "lenth"
                strength = np.abs(lr.t_ratios)
                extra = {"pse": lr.pse, "margin_of_error": lr.margin_of_error,
                         "simultaneous_margin": lr.simultaneous_margin, "t_ratios": lr.t_ratios.tolist(),
                         "standardized": lr.t_ratios.tolist(), "critical": lr.margin_of_error / lr.pse}
            interactions = {f"{factors[a]}*{factors[b]}": v for (a, b), v in interaction_effects(X, y).items()}
            chosen = [f for f, flag in zip(factors, flags) if flag]
            active |= set(chosen)
            ranking = np.nan_to_num(strength, nan=0.0)
            scores = {f: max(scores.get(f, 0.0), float(v / (ranking.max() or 1.0))) for f, v in zip(factors, ranking)}
            per_condition[condition] = {"method": method, "effects": dict(zip(factors, effects.tolist())),
                                        "interactions": interactions, "active": chosen, "runs": len(y), **extra}
        results[response] = {"conditions": per_condition, "active": [f for f in factors if f in active]}
        active_union |= active
    # a response-surface plan needs at least `min_active` factors: top up by the strongest effects
    added = [f for f in sorted(scores, key=scores.get, reverse=True) if f not in active_union]
    added = added[: max(0, study.screening["min_active"] - len(active_union))]
    active_union |= set(added)
    out = {"plan": plan["name"], "factors": factors, "level": level, "responses": results,
           "active_union": [f.name for f in study.factors if f.name in active_union], "added_by_min_active": added}
    with study.store() as store:
        store.save_analysis("screen", out)
    return out


@dataclass
class Surrogate:
    response: str
    condition: str
    factors: list[str]
    model: object
    X: np.ndarray
    y: np.ndarray


def _terms_for(study: Study, response: str, screen_result: dict | None) -> tuple[str | list[str], list[str]]:
    """Model terms and the factors they use: from the screening result, or the study's choice."""
    all_factors = [f.name for f in study.factors]
    terms = study.surrogate["terms"]
    if terms != "screening":
        return terms, all_factors
    if screen_result is None:
        return "quadratic", all_factors
    active = screen_result["responses"].get(response, {}).get("active") or screen_result["active_union"]
    active = active or all_factors
    return "quadratic", [f for f in all_factors if f in active]


def build_surrogate(study: Study, frame: pd.DataFrame, response: str, condition: str,
                    screen_result: dict | None) -> Surrogate:
    """The surrogate of one response at one condition (refitted the same way by every stage)."""
    rows = frame[(frame.condition == condition)]
    rows = rows[np.isfinite(rows[response].astype(float))]
    terms, factors = _terms_for(study, response, screen_result)
    X = rows[coded_columns(study, factors)].to_numpy(float)
    y = rows[response].to_numpy(float)
    if study.surrogate["kind"] == "kriging":
        model = kriging(len(factors)).fit(X, y)
        return Surrogate(response, condition, factors, model, X, y)
    # fewer runs than terms: step down quadratic -> interaction -> linear
    ladder = ["quadratic", "interaction", "linear"]
    candidates = ladder[ladder.index(terms):] if isinstance(terms, str) else [terms]
    chosen = study.surrogate["transform"]
    transforms = {"none": [None], "log": ["log"], "logit": ["logit"],
                  "auto": [None] + [t for t in ("log", "logit") if TRANSFORMS[t][2](y)]}[chosen]
    for candidate in candidates:
        if not isinstance(candidate, str) or candidate == "linear" or \
                len(y) > len(standard_terms(len(factors), candidate)):
            fits = [PolynomialSurface(candidate, factor_names=factors, selection=study.surrogate["selection"],
                                      response_transform=t).fit(X, y) for t in transforms]
            best = max(fits, key=lambda m: np.nan_to_num(m.q2_natural_, nan=-np.inf))  # ties: untransformed
            return Surrogate(response, condition, factors, best, X, y)
    raise AssertionError("the ladder ends with 'linear'")


def fit(study: Study) -> dict:
    """Fit and judge one surrogate per response and condition; stored as the ``fit`` analysis."""
    with warnings.catch_warnings():
        # Kriging hyper-parameters at their bounds are normal on small designs; Q^2 reports the outcome
        warnings.simplefilter("ignore", ConvergenceWarning)
        return _fit(study)


def _fit(study: Study) -> dict:
    frame = finished_runs(study)
    if frame.empty:
        raise StageOrderError(f"{study.path}: no finished run: `dem-cal run` first.")
    with study.store() as store:
        screen_result = store.analysis("screen")
    models, skipped = {}, []
    for response in list(study.responses) + [WALL_TIME]:
        for condition in sorted(frame.condition.unique()):
            if response != WALL_TIME and not study.measures(condition, response):
                continue
            finite = int(np.isfinite(frame.loc[frame.condition == condition, response].astype(float)).sum())
            need = len(_terms_for(study, response, screen_result)[1]) + 1  # a linear model's terms
            if finite < need:  # the other runs of this condition failed: no surrogate, the report still comes
                skipped.append(f"{response}@{condition}: {finite} finished run(s), a linear model needs {need}")
                continue
            s = build_surrogate(study, frame, response, condition, screen_result)
            models[f"{response}@{condition}"] = {"response": response, "condition": condition,
                                                 **quality(s.model, s.X, s.y, s.factors, study.surrogate["folds"])}
    out = {"kind": study.surrogate["kind"], "models": models, "skipped": skipped,
           "q2_threshold": study.surrogate["q2_threshold"]}
    with study.store() as store:
        store.save_analysis("fit", out)
    return out
