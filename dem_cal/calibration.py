"""Stages ``calibrate`` and ``validate``: surrogates + lab targets -> Pareto sets -> verified points.

``calibrate`` builds the normalised errors eps_j(x) = |1 - yhat_j(x)/ybar_j| of every
target (response and condition) from the surrogates, refuses when a surrogate it needs
fails the Q^2 gate, and explores the trade-offs with a weighted-sum sweep and NSGA-II
over the coded box of the factors the surrogates use.  It picks the minimum of
f1 = sqrt(sum eps_j^2), the knee and the point nearest to utopia.  ``validate`` runs
real YADE at the picked points (with replicates) and checks pragmatic congruence
|y_ref - y_sim| <= Delta_j.
"""
from __future__ import annotations

import warnings
import numpy as np
from scipy.stats import qmc
from sklearn.exceptions import ConvergenceWarning

from dem_cal import batch
from dem_cal.analysis import VALIDATE_PLAN, WALL_TIME, build_surrogate, finished_runs, fit
from dem_cal.errors import QualityGateError, StageOrderError
from dem_cal.planning import design_seed, natural_values, run_spec
from dem_cal.study import Study
from optim import congruent, l2_error, pareto_mask, tolerance
from optim.objectives import Limit, Objectives, SecondObjective, Target
from optim.pareto import knee_index, nsga2, utopia_index, weighted_sweep

MATERIAL_PICK = "material"  # the one point a study without factors verifies: its material card's rock
MIN_SPACING = 0.1  # coded distance (max norm) between the points of one sequential batch


PROBABILITY_SAMPLE = 2048  # Sobol points of the factor box searched for the most probably congruent point


def sobol_box(k: int, n: int, seed: int) -> np.ndarray:
    """``n`` scrambled Sobol points of the coded box [-1, 1]^k: where the calibration searches and samples."""
    return 2.0 * qmc.Sobol(k, rng=np.random.default_rng(seed)).random(n) - 1.0


def _target_pairs(study: Study, holdout: bool = False) -> list[tuple]:
    """(target, condition name) for every target at each condition it applies to.

    Held-out conditions and check-only targets (``calibrate: false``) count only with ``holdout``
    (verification): they are predicted, not fitted.
    """
    if not study.targets:
        raise StageOrderError(f"{study.path}: calibration needs 'targets' (lab values) in the study file.")
    names = [c.name for c in (study.conditions if holdout else study.design_conditions)]
    return [(t, c) for t in study.targets if holdout or t.calibrate
            for c in ([t.condition] if t.condition else names) if c in names and study.measures(c, t.response)]


def objectives(study: Study) -> Objectives:
    """The calibration problem of a study: its calibrated targets (each at every condition it applies to),
    constraints and second objective on the fitted surrogates; refused when a target's surrogate fails the
    Q^2 gate."""
    frame = finished_runs(study)
    with study.store() as store:
        screen_result = store.analysis("screen")
        fitted = store.analysis("fit")
    if fitted is None:
        raise StageOrderError(f"{study.path}: `dem-cal fit` first.")
    pairs = _target_pairs(study)
    conditions = [c for _, c in pairs]
    cal = study.calibration
    calibrated = {(t.response, c) for t, c in pairs}  # the surrogates the Q^2 gate judges
    constrained = [(con["response"], c, con["max"]) for con in cal["constraints"] for c in conditions
                   if study.measures(c, con["response"])]
    needed = calibrated | {(r, c) for r, c, _ in constrained}
    second = None
    if cal["second_objective"]:
        response = cal["second_objective"]["response"]
        needed |= {(r, c) for r in (WALL_TIME, response) for c in conditions}
        walls = frame[WALL_TIME].astype(float)
        second = SecondObjective(f"{WALL_TIME}@{conditions[0]}", f"{response}@{conditions[0]}",
                                 float(walls.max()) if len(walls) else 1.0, tuple(cal["second_objective"]["w2"]))
    threshold = study.surrogate["q2_threshold"]
    models = {}
    for response, condition in sorted(needed):
        q2 = fitted["models"][f"{response}@{condition}"]["q2"]
        if (response, condition) in calibrated and not (q2 >= threshold):
            raise QualityGateError(
                f"{study.path}: the surrogate of {response!r} at condition {condition!r} has Q^2 = {q2:.3f}, "
                f"below the study's threshold {threshold}. Augment the design around the region of interest "
                f"(an 'augment_ccd' plan, more centre replicates, or a narrower factor range) and fit again.")
        with warnings.catch_warnings():  # Kriging hyper-parameters at their bounds: Q^2 judged them at fit
            warnings.simplefilter("ignore", ConvergenceWarning)
            models[f"{response}@{condition}"] = build_surrogate(study, frame, response, condition, screen_result)
    factors = [f.name for f in study.factors if any(f.name in s.factors for s in models.values())]
    targets = [Target(f"{t.response}@{c}", float(np.mean(t.values_si)), target_delta(t)) for t, c in pairs]
    limits = [Limit(f"{r}@{c}", maximum) for r, c, maximum in constrained]
    return Objectives(factors, models, targets, limits, second)


def calibrate(study: Study) -> dict:
    """Pareto sets of the calibration objectives and the picked points; stored as ``calibrate``."""
    obj = objectives(study)
    k = len(obj.factors)
    lower, upper = -np.ones(k), np.ones(k)
    cal = study.calibration
    fronts, candidates, picks = {}, [], {}
    problems = obj.problems()
    for name, F in problems.items():
        sweep = weighted_sweep(F, lower, upper, n_weights=cal["weights"], seed=cal["nsga2"]["seed"])
        ga = nsga2(F, lower, upper, **cal["nsga2"])
        X = np.vstack([sweep.pareto_X, ga.pareto_X])
        values = F(X)
        optimal = pareto_mask(values)
        fronts[name] = {f.method: {"X": f.X.tolist(), "F": f.F.tolist(), "optimal": f.optimal.tolist()}
                        for f in (sweep, ga)}
        candidates.append(X)
        if not picks and values.shape[1] >= 2 and optimal.sum() >= 2:
            # knee and utopia on the front of the first problem (the eps_j, or f1-f2 at the first w2)
            picks["knee"] = X[optimal][knee_index(values[optimal])]
            picks["utopia"] = X[optimal][utopia_index(values[optimal])]
    X = np.vstack(candidates)
    f1 = l2_error(obj.eps(X)) + obj.penalty(X)
    picks = {"min_f1": X[int(np.argmin(f1))], **picks}
    picks.setdefault("knee", picks["min_f1"])
    picks.setdefault("utopia", picks["min_f1"])
    # the robust pick: the most likely verified congruent, over the fronts and a Sobol sample of the box
    replicates = cal["replicates"]
    box = sobol_box(k, PROBABILITY_SAMPLE, cal["nsga2"]["seed"])
    search = np.vstack([X, box])
    chance = obj.congruence_probability(search, replicates)[0] - obj.penalty(search)
    picks["max_probability"] = (search[int(np.nanargmax(chance))] if np.isfinite(chance).any()
                                else picks["min_f1"])
    full = np.zeros((1, len(study.factors)))
    picked = {}
    for name, x in picks.items():
        full[:] = 0.0
        for f, v in zip(obj.factors, x):
            full[0, [g.name for g in study.factors].index(f)] = v
        e = obj.eps(x[None, :])[0]
        chance, per_target = obj.congruence_probability(x[None, :], replicates)
        picked[name] = {"probability": float(chance[0]),
                        "probability_per_target": {t.key: float(p) for t, p in zip(obj.targets, per_target[0])},
                        "coded": dict(zip([g.name for g in study.factors], full[0].tolist())),
                        "natural": natural_values(study, full)[0], "eps": dict(zip(obj.labels, e.tolist())),
                        "f1": float(l2_error(e)),
                        "objectives": {n: F(x[None, :])[0].tolist() for n, F in problems.items()},
                        "predicted": {t.key: float(obj.predict(t.key, x[None, :])[0]) for t in obj.targets}}
    ident = identifiability(study, obj, picks["max_probability"])
    out = {"factors": obj.factors, "labels": obj.labels, "fronts": fronts, "picks": picked,
           "targets": {t.key: t.value for t in obj.targets},
           "identifiability": ident, "map": congruence_map(study, obj, picks, ident)}
    with study.store() as store:
        store.save_analysis("calibrate", out)
    return out


MAP_POINTS = 41  # grid points per axis of the congruence map


def congruence_map(study: Study, obj: Objectives, picks: dict[str, np.ndarray], ident: dict) -> dict:
    """Each target's prediction on a slice of the factor box through the robust pick, in natural units.

    The slice spans the two factors the targets are most sensitive to (one when the surrogates use one);
    the others stay at the pick.  ``congruent`` marks where every target is within its Delta, ``picks``
    where each pick lies on the slice: what the report draws.
    """
    sens = np.abs(np.asarray(ident["sensitivity"])).sum(axis=0)
    axes = sorted(np.argsort(-sens)[: min(2, len(obj.factors))].tolist())
    grid = np.linspace(-1.0, 1.0, MAP_POINTS)
    mesh = np.meshgrid(*([grid] * len(axes)), indexing="xy")
    X = np.repeat(picks["max_probability"][None, :], mesh[0].size, axis=0)
    for j, m in zip(axes, mesh):
        X[:, j] = m.ravel()
    shape = mesh[0].shape
    names = [f.name for f in study.factors]

    def natural(coded: np.ndarray) -> list[dict]:
        full = np.zeros((len(coded), len(names)))
        for j, f in enumerate(obj.factors):
            full[:, names.index(f)] = coded[:, j]
        return natural_values(study, full)

    along = [obj.factors[j] for j in axes]
    line = np.repeat(picks["max_probability"][None, :], MAP_POINTS, axis=0)
    values = {}
    for j, name in zip(axes, along):
        column = line.copy()
        column[:, j] = grid
        values[name] = [row[name] for row in natural(column)]
    targets, inside = {}, np.ones(shape, bool)
    for t in obj.targets:
        y = obj.predict(t.key, X).reshape(shape)
        inside &= np.abs(y - t.value) <= t.delta
        targets[t.key] = {"y_ref": t.value, "delta": t.delta, "predicted": y.tolist()}
    return {"factors": along, "values": values, "log": {f.name: f.log for f in study.factors if f.name in along},
            "at": natural(picks["max_probability"][None, :])[0], "targets": targets, "congruent": inside.tolist(),
            "picks": {k: [natural(x[None, :])[0][n] for n in along] for k, x in picks.items()}}


def next_step(point: dict) -> str:
    """What to do after a verification, from how it missed: the seeds' scatter against Delta, the
    surrogate against YADE, or a target the surrogate cannot reach in the box."""
    if point["congruent"]:
        return "verified congruent: write its material card (`dem-cal export STUDY --material PICK`) and use the rock"
    advice = []
    for key, c in point["checks"].items():
        if c["held_out"] or c["congruent"]:
            continue
        sd, pred = c.get("y_sim_std"), c.get("predicted")
        if sd is not None and sd > c["delta"]:
            advice.append(f"{key}: the seeds scatter by {sd:.3g} against a Delta of {c['delta']:.3g}; raise "
                          "`calibration.replicates`, the specimens per run or the resolution")
        elif pred is not None and abs(pred - c["y_ref"]) <= c["delta"]:
            advice.append(f"{key}: the surrogate said {pred:.4g}, YADE gave {c['y_sim_mean']:.4g}; add points "
                          "near the pick (`dem-cal validate` with a `calibration.budget` left)")
        else:
            advice.append(f"{key}: no point of the factor box reaches {c['y_ref']:.4g} on the surrogate; widen "
                          "the factor bounds, or the model cannot (another bond model or resolution)")
    return "; ".join(advice) or "no calibrated target was measured: check the failed runs"


PINNED_SHARE = 0.5     # a factor is pinned when the plausible set spans less than this share of its range
TRADE_OFF_R = 0.6      # |correlation| of two factors within the plausible set that reads as a trade-off
RULED_OUT = 0.05       # a point is ruled out where a target's band misses the 95 % interval of its mean


def identifiability(study: Study, obj: Objectives, pick: np.ndarray) -> dict:
    """Which factors the calibrated targets pin, from the surrogates and their uncertainty.

    The plausible set is sampled: Sobol points of the coded box that no target rules out, i.e. where every
    target's band y_ref +- Delta meets the 1 - RULED_OUT interval of the surrogate's mean response
    (``Objectives.compatible``).  A polynomial's uncertainty of its mean there is its own or its
    leave-one-out error beyond the pure error, whichever is larger: a 3-factor twin's report pinned a bond
    strength the truth lay 70 % from, on the quadratic's own uncertainty, which holds no error of its form
    (docs/robust_pick.md).  The point predictions alone (the congruent
    set, ``congruent_share``) pin a factor on a coefficient the noise put there as readily as on a real
    effect.  Per factor, the share of its range the set spans (pinned below PINNED_SHARE); the factors'
    correlations within the set (trade-offs); and the local sensitivity matrix at the pick, d(y_j/Delta_j)/dx
    (coded), its singular values, rank and condition number.  ``words`` says it for the CLI and the report.
    """
    box = sobol_box(len(obj.factors), 4 * PROBABILITY_SAMPLE, 7)
    deltas = obj.deltas
    y_hat = np.column_stack([obj.predict(t.key, box) for t in obj.targets])
    congruent = np.all(np.abs(y_hat - obj.y_bar) <= deltas, axis=1)
    inside = np.all(obj.compatible(box, 1 - RULED_OUT), axis=1) | congruent
    free = [f.name for f in study.factors if f.name not in obj.factors]  # no surrogate uses them
    span = {}
    for j, name in enumerate(obj.factors):
        span[name] = float(np.ptp(box[inside, j]) / 2.0) if inside.sum() >= 2 else float("nan")
    pinned = [n for n, v in span.items() if v < PINNED_SHARE]
    trade_offs = []
    if inside.sum() > len(obj.factors) + 1 and len(obj.factors) > 1:
        r = np.corrcoef(box[inside].T)
        for a in range(len(obj.factors)):
            for b in range(a + 1, len(obj.factors)):
                if abs(r[a, b]) >= TRADE_OFF_R:
                    trade_offs.append({"factors": [obj.factors[a], obj.factors[b]], "r": float(r[a, b])})
    step = 1e-3
    sens = np.column_stack([(obj.predictions(pick + step * e) - obj.predictions(pick - step * e)) / (2 * step) / deltas
                            for e in np.eye(len(obj.factors))])
    sv = np.linalg.svd(sens, compute_uv=False)
    rank = int(np.sum(sv > 1e-2 * sv.max())) if sv.size and sv.max() > 0 else 0
    loose = [n for n in obj.factors if n not in pinned] + free
    words = (f"the targets pin {len(pinned)} of {len(study.factors)} factors"
             + (f" ({', '.join(pinned)})" if pinned else ""))
    if inside.sum() < 2:
        words = ("no sampled point is left plausible by every target on the surrogates: nothing is pinned inside "
                 "the factor box")
    for t in trade_offs:
        words += (f"; {t['factors'][0]} and {t['factors'][1]} trade off along the plausible set "
                  f"(r = {t['r']:+.2f})")
    if loose and inside.sum() >= 2:
        words += (f"; {', '.join(loose)} {'stays' if len(loose) == 1 else 'stay'} free (the plausible set spans "
                  + ", ".join(f"{span[n]:.0%}" if n in span else "all" for n in loose)
                  + " of their range): a response that depends on them would pin them")
    return {"sampled": int(len(box)), "congruent_share": float(congruent.mean()),
            "plausible_share": float(inside.mean()), "span": span, "pinned": pinned,
            "free": loose, "trade_offs": trade_offs, "sensitivity": sens.tolist(),
            "singular_values": sv.tolist(), "rank": rank,
            "condition": float(sv.max() / sv.min()) if sv.size and sv.min() > 0 else float("inf"),
            "words": words}


DEFAULT_RELATIVE_TOLERANCE = 0.1


def target_delta(target) -> float:
    """Delta_j of a target: from the lab replicates, or absolute/relative (10 % when not given)."""
    if target.tolerance_kind == "replicates":
        return tolerance(target.values_si, "replicates")
    return tolerance(target.values_si, target.tolerance_kind, target.tolerance or DEFAULT_RELATIVE_TOLERANCE
                     if target.tolerance_kind == "relative" else target.tolerance)


def _stage_plan(study: Study, name: str, family: str, points: list[tuple[str, dict, dict]],
                replicates: int, holdout: bool = False, design: bool = False) -> list[tuple]:
    """Write a stage plan (points given as (kind, coded, natural)) with its jobs and runs; return the jobs.

    With ``holdout`` (verification) the held-out conditions run too.  ``design`` points (a sequential
    round's) take their seeds as the design's do (``design_seed``); a verification's replicates run
    seed, seed+1, ...
    """
    hashes = study.code_hashes()
    rows, jobs, runs = [], [], {}
    for p, (kind, coded, values) in enumerate(points):
        rows.append({"point": p, "kind": kind, "coded": coded, "natural": values})
        for condition in (study.conditions if holdout else study.design_conditions):
            for rep in range(replicates):
                seed = design_seed(study, [coded[f.name] for f in study.factors], rep) if design else study.seed + rep
                spec = run_spec(study, values, condition, seed, hashes)
                jobs.append((p, condition.name, rep, spec["run_id"]))
                runs[spec["run_id"]] = spec
    with study.store() as store:
        store.replace_plan(name, family, [f.name for f in study.factors], {"points": [r[0] for r in points]},
                           rows, jobs, list(runs.values()))
    return jobs


def probable_points(obj: Objectives, n: int, replicates: int, seed: int = 0) -> np.ndarray:
    """``n`` coded points (rows over ``obj.factors``) where a verification is most likely congruent, at
    least MIN_SPACING apart (coded, max norm): where a new batch of runs most sharpens the surrogates
    around the congruent set."""
    box = sobol_box(len(obj.factors), PROBABILITY_SAMPLE, seed)
    chance = obj.congruence_probability(box, replicates)[0] - obj.penalty(box)
    chosen: list[np.ndarray] = []
    for i in np.argsort(-np.nan_to_num(chance, nan=-np.inf)):
        if all(np.max(np.abs(box[i] - c)) >= MIN_SPACING for c in chosen):
            chosen.append(box[i])
        if len(chosen) == n:
            break
    return np.array(chosen)


def sequential_validate(study: Study, budget: int, on_event=None) -> dict:
    """Validate; while no pick verifies congruent and the run budget allows, add a batch of design points
    (as many as the executor runs at once) where verification is most likely congruent, run them at every
    design condition, refit, recalibrate and verify again.  Each round is a plan ``@round<i>`` in the store.
    A budget too small for a full batch buys a smaller one (down to one point) rather than none: a
    15-point CCD with two verification seeds inside a 20-run goal leaves 3 runs, one point and its
    verification.  The budget counts the rounds already in the store: run again, the loop goes on from its
    last round (``@round<i+1>``) with what the budget has left, and a raised budget buys more rounds."""
    with study.store() as store:
        rounds = list((store.analysis("validate") or {}).get("rounds", []))
    result = validate(study, on_event=on_event)
    used, round_ = sum(r["runs"] for r in rounds), max((r["round"] for r in rounds), default=0)
    jobs = max(1, int(study.executor.get("jobs") or 1))
    replicates = study.calibration["replicates"]
    while study.factors and not any(result["congruent"].values()):  # a card's rock has nothing to move
        verification = len(result["congruent"]) * len(study.conditions) * replicates
        batch_size = min(jobs, (budget - used - verification) // len(study.design_conditions))
        if batch_size < 1:
            break
        cost = batch_size * len(study.design_conditions) + verification
        obj = objectives(study)
        coded_rows = probable_points(obj, batch_size, replicates, seed=round_ + 1)
        points = []
        for row in coded_rows:
            coded = {f.name: 0.0 for f in study.factors} | {n: float(v) for n, v in zip(obj.factors, row)}
            full = np.array([[coded[f.name] for f in study.factors]])
            points.append(("sequential", coded, natural_values(study, full)[0]))
        round_ += 1
        _stage_plan(study, f"@round{round_}", "sequential", points, 1, design=True)
        batch.run(study, plans=[f"@round{round_}"], on_event=on_event)
        fit(study)
        cal = calibrate(study)
        result = validate(study, on_event=on_event)
        used += cost
        rounds.append({"round": round_, "points": len(points), "runs": cost,
                       "probability": {k: cal["picks"][k]["probability"] for k in result["congruent"]},
                       "congruent": dict(result["congruent"])})
    result.update(rounds=rounds, round_runs=used)
    with study.store() as store:
        store.save_analysis("validate", result)
    return result


def validate(study: Study, on_event=None) -> dict:
    """Run YADE at the picked points with replicates; compare with surrogate and lab; stored as ``validate``.

    A study without factors verifies its material card: one point, the card's rock (pick ``material``)."""
    with study.store() as store:
        cal = store.analysis("calibrate")
    if not study.factors:
        cal = {"picks": {MATERIAL_PICK: {"coded": [], "natural": {}, "predicted": {}}}}
        chosen = [MATERIAL_PICK]
    elif cal is None:
        raise StageOrderError(f"{study.path}: `dem-cal calibrate` first.")
    else:
        chosen = list(dict.fromkeys(study.calibration["verify"]))
    picks = [(name, cal["picks"][name]["coded"], cal["picks"][name]["natural"]) for name in chosen]
    jobs = _stage_plan(study, VALIDATE_PLAN, "verification", picks, study.calibration["replicates"], holdout=True)
    batch.run(study, plans=[VALIDATE_PLAN], on_event=on_event, vtk_every_steps=study.calibration["vtk_every_steps"])
    frame = finished_runs(study, plans=[VALIDATE_PLAN])
    results = {}
    for p, name in enumerate(chosen):
        rows = frame[frame.point == p]
        checks = {}
        held_out = {c.name for c in study.conditions if c.holdout}
        for t, c in _target_pairs(study, holdout=True):
            sim = rows[rows.condition == c][t.response].astype(float).to_numpy()
            key = f"{t.response}@{c}"
            y_ref = float(np.mean(t.values_si))
            delta = target_delta(t)
            y_sim = float(np.mean(sim)) if len(sim) else float("nan")
            checks[key] = {"y_ref": y_ref, "delta": delta, "y_sim_mean": y_sim,
                           "y_sim_runs": sim.tolist(), "y_sim_std": float(np.std(sim, ddof=1)) if len(sim) > 1 else None,
                           "predicted": cal["picks"][name]["predicted"].get(key),
                           "held_out": c in held_out or not t.calibrate,
                           "congruent": bool(len(sim)) and bool(congruent(y_ref, y_sim, delta)),
                           "eps": float(abs(1 - y_sim / y_ref)) if len(sim) else None}
        planned = sum(1 for j in jobs if j[0] == p)
        results[name] = {"natural": cal["picks"][name]["natural"], "checks": checks,
                         "congruent": all(v["congruent"] for v in checks.values() if not v["held_out"]),
                         "held_out_congruent": {k: v["congruent"] for k, v in checks.items() if v["held_out"]},
                         "runs": rows.run_id.tolist(), "failed_runs": planned - len(rows)}
        results[name]["next_step"] = next_step(results[name])
    out = {"points": results, "congruent": {k: v["congruent"] for k, v in results.items()}}
    with study.store() as store:
        store.save_analysis("validate", out)
    return out
