"""Stage ``report``: one self-contained HTML file per study, figures embedded (PNGs kept beside it)."""
from __future__ import annotations

import base64
import html
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from dem_cal.batch import run_dir_of  # noqa: E402
from dem_cal.calibration import target_delta  # noqa: E402
from dem_cal.correlations import beverloo_fit  # noqa: E402
from dem_cal.analysis import VALIDATE_PLAN  # noqa: E402
from dem_cal.results import results_frame  # noqa: E402
from dem_cal.store import Store  # noqa: E402
from dem_cal.study import Study  # noqa: E402
from doe.screening import half_normal_quantiles  # noqa: E402
from surrogates import design_matrix, parse_terms  # noqa: E402


class _Figures:
    def __init__(self, folder: Path):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        self.parts: list[str] = []

    def add(self, fig, name: str, caption: str) -> None:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
        fig.savefig(self.folder / f"{name}.png", dpi=110, bbox_inches="tight")
        plt.close(fig)
        data = base64.b64encode(buf.getvalue()).decode()
        self.parts.append(f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                          f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    def take(self) -> list[str]:
        """The figures added since the last call, as HTML."""
        parts, self.parts = self.parts, []
        return parts


def _table(frame: pd.DataFrame) -> str:
    return frame.to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="", border=0, classes="t")


def _effects(fig_set: _Figures, screen: dict) -> None:
    responses = list(screen["responses"])
    fig, axes = plt.subplots(2, len(responses), figsize=(3.2 * len(responses), 6.0), squeeze=False)
    for ax, hn, response in zip(axes[0], axes[1], responses):
        conds = screen["responses"][response]["conditions"]
        if not conds:
            continue
        res = next(iter(conds.values()))
        names = list(res["effects"])
        values = np.array([res["effects"][n] for n in names])
        active = [n in res["active"] for n in names]
        order = np.argsort(np.abs(values))
        hn.scatter(half_normal_quantiles(len(values)), np.abs(values)[order],
                   c=["tab:red" if active[i] else "tab:gray" for i in order], s=18)
        for q, i in zip(half_normal_quantiles(len(values)), order):
            hn.annotate(names[i], (q, abs(values[i])), fontsize=5)
        hn.set_xlabel("half-normal quantile", fontsize=7)
        hn.set_ylabel("|effect|", fontsize=7)
        hn.tick_params(labelsize=6)
        ax.barh(names, np.abs(values), color=["tab:red" if a else "tab:gray" for a in active])
        if res["method"] == "lenth":
            ax.axvline(res["margin_of_error"], ls="--", c="k", lw=0.8, label="Lenth ME")
            ax.legend(fontsize=7)
        ax.set_title(f"{response}\n({res['method']})", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("|main effect|", fontsize=7)
    fig_set.add(fig, "screen_effects", "Screening: absolute main effects per response and their half-normal "
                "plot (red: active)")


def _parity(fig_set: _Figures, fitted: dict, keys: list[str]) -> None:
    fig, axes = plt.subplots(2, len(keys), figsize=(3.2 * len(keys), 6.0), squeeze=False)
    for ax, res_ax, key in zip(axes[0], axes[1], keys):
        m = fitted["models"][key]
        obs, fit, loo = map(np.asarray, (m["observed"], m["fitted"], m["loo_prediction"]))
        res_ax.scatter(fit, obs - fit, s=14)
        res_ax.axhline(0, color="k", lw=0.7)
        res_ax.set_xlabel("fitted", fontsize=7)
        res_ax.set_ylabel("residual (YADE - fitted)", fontsize=7)
        res_ax.tick_params(labelsize=7)
        ax.scatter(obs, fit, s=14, label="fitted")
        ax.scatter(obs, loo, s=14, marker="x", label="leave-one-out")
        lo, hi = min(obs.min(), fit.min()), max(obs.max(), fit.max())
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.7)
        ax.set_title(f"{key}\nR2={m.get('r2', np.nan):.3f} Q2={m.get('q2', np.nan):.3f}", fontsize=8)
        ax.set_xlabel("YADE", fontsize=7)
        ax.set_ylabel("surrogate", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    fig_set.add(fig, "surrogate_parity", "Surrogates: predicted against simulated (fitted and leave-one-out), "
                "and residuals against fitted")


def _surfaces(fig_set: _Figures, fitted: dict, keys: list[str]) -> None:
    """Response surface of each polynomial over its first two factors (the others at their centre)."""
    keys = [k for k in keys if "coef" in fitted["models"][k]]
    if not keys:
        return
    fig, axes = plt.subplots(1, len(keys), figsize=(3.4 * len(keys), 3.0), squeeze=False)
    grid = np.linspace(-1, 1, 41)
    for ax, key in zip(axes[0], keys):
        m = fitted["models"][key]
        factors = m["factors"]
        terms = parse_terms(m["terms"][1:], factors)
        if len(factors) == 1:
            ax.plot(grid, design_matrix(grid[:, None], terms) @ np.array(m["coef"]))
            ax.set_xlabel(f"coded {factors[0]}", fontsize=7)
        else:
            a, b = np.meshgrid(grid, grid)
            X = np.zeros((a.size, len(factors)))
            X[:, 0], X[:, 1] = a.ravel(), b.ravel()
            z = (design_matrix(X, terms) @ np.array(m["coef"])).reshape(a.shape)
            cs = ax.contourf(a, b, z, levels=12, cmap="viridis")
            fig.colorbar(cs, ax=ax).ax.tick_params(labelsize=6)
            ax.set_xlabel(f"coded {factors[0]}", fontsize=7)
            ax.set_ylabel(f"coded {factors[1]}", fontsize=7)
        ax.set_title(key, fontsize=8)
        ax.tick_params(labelsize=7)
    fig_set.add(fig, "response_surfaces", "Response surfaces over the first two factors of each model "
                "(other factors at their centre)")


def _fronts(fig_set: _Figures, cal: dict) -> None:
    for name, methods in cal["fronts"].items():
        F_any = np.asarray(next(iter(methods.values()))["F"])
        if F_any.shape[1] < 2:
            continue
        fig, ax = plt.subplots(figsize=(4.2, 3.4))
        for method, style in (("weighted_sum", dict(marker="o", s=26)), ("nsga2", dict(marker=".", s=12))):
            F = np.asarray(methods[method]["F"])
            opt = np.asarray(methods[method]["optimal"], bool)
            ax.scatter(F[opt, 0], F[opt, 1], label=f"{method} (Pareto)", **style)
        labels = ["f1", "f2"] if name.startswith("f1_f2") else cal["labels"][:2]
        ax.set_xlabel(labels[0], fontsize=8)
        ax.set_ylabel(labels[1], fontsize=8)
        for pick, p in cal["picks"].items():
            f = p["objectives"][name]
            ax.scatter(f[0], f[1], marker="*", s=120, edgecolor="k", label=pick)
        ax.legend(fontsize=6)
        ax.set_title(name, fontsize=8)
        fig_set.add(fig, f"pareto_{name}".replace("=", "_"), f"Pareto front {name}: weighted sweep and NSGA-II")


def _verification(fig_set: _Figures, val: dict) -> None:
    first = next(iter(val["points"].values()))
    keys = list(first["checks"])
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3.0), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for i, (pick, res) in enumerate(val["points"].items()):
            c = res["checks"][key]
            ax.axhspan(c["y_ref"] - c["delta"], c["y_ref"] + c["delta"], color="tab:green", alpha=0.15)
            ax.axhline(c["y_ref"], color="tab:green", lw=1)
            ax.scatter([i] * len(c["y_sim_runs"]), c["y_sim_runs"], color="tab:blue", s=16)
            if c["predicted"] is not None:
                ax.scatter([i], [c["predicted"]], marker="x", color="tab:red", s=40)
        ax.set_xticks(range(len(val["points"])), list(val["points"]), fontsize=7)
        ax.set_title(f"{key}\n(band: lab +- Delta; x: surrogate)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig_set.add(fig, "verification", "Verification: YADE runs at the picked points against the lab targets")


def _predicted_measured(fig_set: _Figures, val: dict) -> None:
    """Per response: YADE at each pick against the lab at every condition (calibrated on: filled, held out: open)."""
    checks = [(pick, key, c) for pick, res in val["points"].items() for key, c in res["checks"].items()]
    if not any(c.get("held_out") for _, _, c in checks):
        return
    responses = list(dict.fromkeys(key.split("@")[0] for _, key, _ in checks))
    fig, axes = plt.subplots(1, len(responses), figsize=(3.4 * len(responses), 3.2), squeeze=False)
    for ax, response in zip(axes[0], responses):
        mine = [(pick, key, c) for pick, key, c in checks if key.split("@")[0] == response]
        lo = min(min(c["y_ref"] - c["delta"], c["y_sim_mean"]) for _, _, c in mine)
        hi = max(max(c["y_ref"] + c["delta"], c["y_sim_mean"]) for _, _, c in mine)
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=1)
        for pick, key, c in mine:
            ax.errorbar([c["y_ref"]], [c["y_sim_mean"]], xerr=[c["delta"]], fmt="o", capsize=2, ms=5,
                        mfc="none" if c.get("held_out") else "tab:blue", color="tab:blue")
            ax.annotate(key.split("@")[1], (c["y_ref"], c["y_sim_mean"]), fontsize=6)
        ax.set_xlabel(f"lab {response}", fontsize=8)
        ax.set_ylabel("YADE (verification)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig_set.add(fig, "predicted_measured", "Predicted against measured: filled = calibrated on, open = held out "
                "(bars: lab +- Delta)")


def _curves(fig_set: _Figures, study: Study, rows: pd.DataFrame, caption: str) -> None:
    """The series the scene declares as plots (``plots`` in its JSON), one line (per group) per run; a figure
    per scene of the study."""
    for scene in study.scenes:
        mine = rows[[study.scene_of(c) is scene for c in rows.condition]] if len(rows) else rows
        _scene_curves(fig_set, study, scene.plots, mine, caption if len(study.scenes) == 1 else
                      f"{caption} ({scene.name})", "curves" if scene is study.scene else f"curves_{scene.name}")


def _scene_curves(fig_set: _Figures, study: Study, plots: dict, rows: pd.DataFrame, caption: str,
                  name_of_figure: str) -> None:
    if rows.empty or not plots:
        return
    fig, axes = plt.subplots(1, len(plots), figsize=(4.5 * len(plots), 3.3), squeeze=False)
    plotted = False
    for _, r in rows.iterrows():
        path = run_dir_of(study, r.run_id) / "series.csv"
        if not path.exists():
            continue
        s = pd.read_csv(path)
        for ax, (name, (x, y, *group)) in zip(axes[0], plots.items()):
            part = s[s.series == name] if "series" in s.columns else s
            if part.empty or x not in part or y not in part:
                continue
            label = f"{r.point_kind} {r.condition} rep {r.replicate}"
            pieces = [g for _, g in part.groupby(group[0])] if group and group[0] in part else [part]
            color = None
            for piece in pieces:  # one line per group (e.g. per rock), one colour per run
                color = ax.plot(piece[x], piece[y], lw=1, color=color, label=label)[0].get_color()
                label = None
            ax.set_xlabel(x, fontsize=8)
            ax.set_ylabel(y, fontsize=8)
            ax.set_title(name, fontsize=8)
            plotted = True
    if plotted:
        for ax in axes[0]:
            ax.legend(fontsize=6)
            ax.tick_params(labelsize=7)
        fig_set.add(fig, name_of_figure, caption)
    else:
        plt.close(fig)


def _maps(fig_set: _Figures, study: Study, row: pd.Series) -> None:
    """The scene's declared heat maps (``maps`` in its JSON) of one run, a panel per group value."""
    path = run_dir_of(study, row.run_id) / "series.csv"
    maps = study.scene_of(row.condition).maps
    if not maps or not path.exists():
        return
    s = pd.read_csv(path)
    for name, (x, y, value, *group) in maps.items():
        part = s[s.series == name]
        if part.empty:
            continue
        pieces = list(part.groupby(group[0])) if group else [(name, part)]
        fig, axes = plt.subplots(1, len(pieces), figsize=(4.2 * len(pieces), 3.2), squeeze=False)
        for ax, (key, piece) in zip(axes[0], pieces):
            grid = piece.pivot_table(index=y, columns=x, values=value)
            mesh = ax.pcolormesh(grid.columns, grid.index, grid.to_numpy(), shading="nearest")
            fig.colorbar(mesh, ax=ax).ax.tick_params(labelsize=6)
            ax.set_xlabel(x, fontsize=8)
            ax.set_ylabel(y, fontsize=8)
            ax.set_title(f"{value}, {group[0]} {key}" if group else value, fontsize=8)
            ax.tick_params(labelsize=7)
        fig_set.add(fig, f"map_{name}", f"{name} of run {row.run_id} ({row.point_kind}, {row.condition})")


BEVERLOO_PUBLISHED = "C = 0.55-0.65, k = 1-2 for spheres through circular orifices (secondary quotations)"


def beverloo_table(study: Study, frame: pd.DataFrame) -> pd.DataFrame:
    """C and k of Beverloo's law fitted per design point over the study's outlet-size conditions."""
    spec = study.raw["report"]["beverloo"]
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
        rows.append({"plan": plan, "point": point, **{f.name: first[f.name] for f in study.factors},
                     "outlets": len(set(outlet)), "bulk density kg/m^3": rho_b, "C": fit.C, "C se": fit.C_se,
                     "k": fit.k, "k se": fit.k_se, "exponent": fit.exponent, "RMSE kg/s": fit.rmse_kg_s,
                     "_fit": fit, "_x": outlet.to_numpy(float), "_y": g[spec["response"]].to_numpy(float),
                     "_rho": rho_b, "_d": float(params[spec["particle_size"]]), "_depth": depth})
    return pd.DataFrame(rows)


def _beverloo(fig_set: _Figures, study: Study, frame: pd.DataFrame) -> list[str]:
    table = beverloo_table(study, frame)
    if table.empty or "_fit" not in table:
        return ["<p>no design point has finished runs at three or more outlet sizes</p>"]
    fig, ax = plt.subplots(figsize=(4.8, 3.4))
    for _, r in table.dropna(subset=["C"]).iterrows():
        xs = np.linspace(min(r["_x"]), max(r["_x"]), 50)
        line = ax.plot(xs * 1e3, r["_fit"].predict(xs, r["_rho"], r["_d"], r["_depth"]) * 1e3, lw=1)[0]
        ax.scatter(r["_x"] * 1e3, r["_y"] * 1e3, color=line.get_color(), s=14,
                   label=f"{r['plan']}:{r['point']} C={r['C']:.2f} k={r['k']:.2f}")
    ax.set_xlabel("outlet size, mm", fontsize=8)
    ax.set_ylabel("mass flow rate, g/s", fontsize=8)
    ax.legend(fontsize=6)
    fig_set.add(fig, "beverloo", "Beverloo fits over the outlet sweep")
    shown = table[[c for c in table.columns if not c.startswith("_")]]
    return fig_set.take() + [_table(shown), f"<p>Published: {BEVERLOO_PUBLISHED}. A slot outlet uses the "
                                            f"exponent 1.5 with the slot length; its C is not the circular C.</p>"]


def point_load_strength(force_n, size_m):
    """Hiramatsu & Oka (1966) strength 2.8 F / (pi d^2) of a particle of size d crushed by force F."""
    return 2.8 * np.asarray(force_n, float) / (np.pi * np.asarray(size_m, float) ** 2)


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
        rows.append(row)
    return pd.DataFrame(rows)


def _size_effect(fig_set: _Figures, study: Study, frame: pd.DataFrame) -> list[str]:
    table = size_effect_table(study, frame)
    spec = study.raw["report"]["size_effect"]
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.3))
    size_mm = table["size m"] * 1e3
    per_newton_mpa = point_load_strength(1.0, table["size m"]) / 1e6
    for ax, scale, unit in ((axes[0], 1.0, spec["response"]),
                            (axes[1], per_newton_mpa, "strength 2.8F/(pi d^2), MPa")):
        if "lab" in table:
            ax.errorbar(size_mm, table["lab"] * scale, yerr=table["Delta"] * scale, fmt="o", color="k",
                        capsize=3, label="lab +- Delta")
        ax.scatter(size_mm, table["design runs mean"] * scale, marker=".", color="0.6", label="design runs (mean)")
        ax.scatter(size_mm, table["verification mean"] * scale, marker="x", color="tab:red", s=40,
                   label="verification (mean)")
        ax.set_xlabel("size, mm", fontsize=8)
        ax.set_ylabel(unit, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    fig_set.add(fig, "size_effect", "Size effect: lab and simulated break force and strength against size")
    return fig_set.take() + [_table(table)]


def expectation_table(study: Study, frame: pd.DataFrame) -> pd.DataFrame:
    """Each expectation: the response's mean at every value of the parameter (finished design runs), and
    whether it moves the expected way at every step (holds), mostly (Spearman's rho of the means beyond
    +-0.8 the right way) or not."""
    from scipy.stats import spearmanr

    rows = []
    ok = frame[(frame.status == "ok") & ~frame.plan.str.startswith("@")] if len(frame) else frame
    for spec in study.raw["report"]["expectations"]:
        x, response = spec["x"], spec["response"]
        means = ok.groupby(x)[response].apply(lambda v: float(np.nanmean(v.astype(float)))) if len(ok) else pd.Series()
        order = spec.get("order") or sorted(means.index)
        levels = [v for v in order if v in means.index and ("above" not in spec or v >= spec["above"] - 1e-12)]
        y = np.array([means[v] for v in levels])
        sign = 1 if spec["trend"] == "increasing" else -1
        steps = np.sign(np.diff(y)) * sign
        if len(y) < 2 or not np.all(np.isfinite(y)):
            verdict, rho = "not enough runs", float("nan")
        else:
            rho = float(spearmanr(np.arange(len(y)), y)[0]) if len(y) > 2 else float(np.sign(y[1] - y[0]))
            verdict = "holds" if np.all(steps > 0) else "mostly" if sign * rho >= 0.8 - 1e-9 else "does not hold"
        where = f" above {spec['above']:g}" if "above" in spec else ""
        rows.append({"expectation": f"{response} {spec['trend']} with {x}{where}", "verdict": verdict,
                     "Spearman rho": rho, **{f"{x}={v:g}" if not isinstance(v, str) else f"{x}={v}": yi
                                            for v, yi in zip(levels, y)}})
    table = pd.DataFrame(rows)
    fixed = ["expectation", "verdict", "Spearman rho"]
    seen = [c for c in table.columns if c not in fixed]  # "x=value" columns, as they first appear

    def place(column: str) -> tuple:
        name, value = column.split("=", 1)
        first = next(k for k, c in enumerate(seen) if c.split("=", 1)[0] == name)
        try:
            return first, float(value), 0
        except ValueError:  # a choice or file: as the expectations list it
            return first, float("inf"), seen.index(column)

    return table[[c for c in fixed if c in table.columns] + sorted(seen, key=place)]


def _expectations(fig_set: _Figures, study: Study, frame: pd.DataFrame) -> list[str]:
    """The expectation table and its figure, then the design runs' series and the first run's maps."""
    table = expectation_table(study, frame)
    specs = study.raw["report"]["expectations"]
    fig, axes = plt.subplots(1, len(specs), figsize=(3.4 * len(specs), 3.0), squeeze=False)
    ok = frame[(frame.status == "ok") & ~frame.plan.str.startswith("@")] if len(frame) else frame
    for ax, spec, (_, row) in zip(axes[0], specs, table.iterrows()):
        if len(ok):
            order = spec.get("order") or sorted(ok[spec["x"]].dropna().unique())
            pos = {v: k for k, v in enumerate(order)}
            xs = ok[spec["x"]].map(pos) if spec.get("order") else ok[spec["x"]]
            ax.scatter(xs, ok[spec["response"]].astype(float), s=14)
            if spec.get("order"):
                ax.set_xticks(range(len(order)), [str(v) for v in order], fontsize=7)
            elif all(v > 0 for v in order) and max(order) / min(order) > 20:
                ax.set_xscale("log")
        ax.set_xlabel(spec["x"], fontsize=8)
        ax.set_ylabel(spec["response"], fontsize=8)
        ax.set_title(f"{spec['trend']}: {row['verdict']}", fontsize=8)
        ax.tick_params(labelsize=7)
    fig_set.add(fig, "expectations", "Face-validity expectations: each response against the swept parameter")
    if len(ok):
        _curves(fig_set, study, ok, "Series of the design runs")
        _maps(fig_set, study, ok.iloc[0])
    return fig_set.take() + [_table(table)]


def report(study: Study) -> Path:
    """Write ``<study_dir>/report/report.html`` from what the store holds; stages not run are said so."""
    folder = study.study_dir / "report"
    figs = _Figures(folder)
    with Store(study.study_dir / "store.sqlite") as store:
        screen, fitted = store.analysis("screen"), store.analysis("fit")
        cal, val = store.analysis("calibrate"), store.analysis("validate")
        plans = store.plans()
    frame = results_frame(study)
    sections = [f"<h1>dem-cal report: {html.escape(study.name)}</h1>",
                f"<p>Scene <b>{', '.join(s.name for s in study.scenes)}</b> at fidelity <b>{study.fidelity}</b>; "
                f"{len(frame)} jobs, {int((frame.status == 'ok').sum()) if len(frame) else 0} finished ok.</p>",
                "<h2>Design and responses</h2>"]
    sections.append(_table(pd.DataFrame([{"plan": p["plan"], "family": p["family"], "factors": ", ".join(p["factors"]),
                                          "runs": int((frame.plan == p["plan"]).sum()) if len(frame) else 0}
                                         for p in plans])))
    if len(frame):
        cols = ["plan", "point", "point_kind", "condition", "replicate", "status", "failure_class"] + \
               [f.name for f in study.factors] + study.responses + ["wall_time_s"]
        sections.append(f"<details><summary>all {len(frame)} jobs</summary>{_table(frame[cols])}</details>")
    sections.append("<h2>Screening</h2>")
    if screen:
        _effects(figs, screen)
        sections += figs.take()
        sections.append(_table(pd.DataFrame([{"response": r, "active factors": ", ".join(v["active"])}
                                             for r, v in screen["responses"].items()])))
    else:
        sections.append("<p>not run (<code>dem-cal screen</code>)</p>")
    if (study.raw.get("report") or {}).get("beverloo") and len(frame):
        sections.append("<h2>Beverloo</h2>")
        sections += _beverloo(figs, study, frame)
    if (study.raw.get("report") or {}).get("expectations"):
        sections.append("<h2>Expectations</h2>")
        sections += _expectations(figs, study, frame)
    if (study.raw.get("report") or {}).get("size_effect"):
        sections.append("<h2>Size effect</h2>")
        sections += _size_effect(figs, study, frame)
    sections.append("<h2>Surrogates</h2>")
    if fitted:
        quality = pd.DataFrame([{"model": k, "runs": m["runs"], "terms": len(m.get("terms", [])) or None,
                                 "R2": m.get("r2"), "adj R2": m.get("adj_r2"), "Q2": m.get("q2"),
                                 "RMSE": m.get("rmse"), "CV RMSE": m.get("cv_rmse"),
                                 "Kriging Q2": m.get("kriging_q2"),
                                 "lack-of-fit p": (m.get("lack_of_fit") or {}).get("p_value")}
                                for k, m in fitted["models"].items()])
        sections.append(_table(quality))
        sobol = pd.DataFrame([{"model": k, **{f"S1 {f}": v for f, v in m["sobol"].get("S1", {}).items()},
                               **{f"ST {f}": v for f, v in m["sobol"].get("ST", {}).items()}}
                              for k, m in fitted["models"].items() if "sobol" in m])
        if len(sobol):
            sections.append("<p>Sobol indices on the surrogates (SALib, coded box): first order S1, total ST</p>")
            sections.append(_table(sobol))
        keys = [k for k in fitted["models"] if any(k.startswith(t.response + "@") for t in study.targets)] or \
            list(fitted["models"])[:3]
        _parity(figs, fitted, keys)
        _surfaces(figs, fitted, keys)
        sections += figs.take()
    else:
        sections.append("<p>not run (<code>dem-cal fit</code>)</p>")
    sections.append("<h2>Calibration</h2>")
    if cal:
        _fronts(figs, cal)
        sections += figs.take()
        sections.append(_table(pd.DataFrame([{"pick": k, "f1": p["f1"], "P(congruent)": p["probability"],
                                              **p["natural"], **p["predicted"]}
                                             for k, p in cal["picks"].items()])))
        ident = cal["identifiability"]
        sections.append(f"<p><b>Identifiability.</b> {html.escape(ident['words'])}. Local sensitivity at the "
                        f"robust pick: rank {ident['rank']} of {len(cal['factors'])}, condition number "
                        f"{ident['condition']:.3g}; {ident['congruent_share']:.1%} of {ident['sampled']} sampled "
                        "points meet every target on the surrogates.</p>")
        sections.append(_table(pd.DataFrame([{"factor": n, "share of its range the congruent set spans": v,
                                              "pinned": n in ident["pinned"]} for n, v in ident["span"].items()])))
    else:
        sections.append("<p>not run (<code>dem-cal calibrate</code>)</p>")
    sections.append("<h2>Verification</h2>")
    if val:
        _verification(figs, val)
        _predicted_measured(figs, val)
        checked = frame[(frame.plan == VALIDATE_PLAN) & (frame.status == "ok")]
        _curves(figs, study, checked, "Series of the verification runs")
        if len(checked):
            _maps(figs, study, checked.iloc[0])
        sections += figs.take()
        rows = [{"pick": pick, "response": key, "lab": c["y_ref"], "Delta": c["delta"], "YADE mean": c["y_sim_mean"],
                 "surrogate": c["predicted"], "eps": c["eps"], "congruent": c["congruent"],
                 "held out": bool(c.get("held_out"))}
                for pick, res in val["points"].items() for key, c in res["checks"].items()]
        sections.append(_table(pd.DataFrame(rows)))
        verdict = ", ".join(f"{k}: {'congruent' if v else 'NOT congruent'}" for k, v in val["congruent"].items())
        sections.append(f"<p><b>Pragmatic congruence</b> |y_ref - y_sim| &le; &Delta; (calibration targets): "
                        f"{verdict}</p>")
        for pick, res in val["points"].items():
            held = res.get("held_out_congruent") or {}
            if held:
                hits = sum(held.values())
                sections.append(f"<p><b>Held-out predictions</b> ({pick}): {hits} of {len(held)} congruent: "
                                + ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in held.items()) + "</p>")
    else:
        sections.append("<p>not run (<code>dem-cal validate</code>)</p>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto} table.t{border-collapse:collapse;"
             "font-size:12px} table.t td,table.t th{padding:2px 6px;border-bottom:1px solid #ddd}"
             " figure{display:inline-block;margin:6px}")
    path = folder / "report.html"
    path.write_text(f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(study.name)}</title>"
                    f"<style>{style}</style></head><body>{''.join(sections)}</body></html>")
    return path
