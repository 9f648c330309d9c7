"""Stage ``report``: one self-contained HTML file per study, rendered from what the store holds.

The page leads with the verdict (per pick: congruent or not, the probability, each target, the
parameters in engineering units and the next step), then the design, screening, surrogates,
calibration and verification.  Figures are embedded (PNGs kept beside the page); the HTML comes
from ``templates/report.html.j2``.  Numbers are shown in engineering units (``dem_cal.units``).
"""
from __future__ import annotations

import base64
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import jinja2  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from dem_cal.analysis import VALIDATE_PLAN  # noqa: E402
from dem_cal.batch import run_dir_of  # noqa: E402
from dem_cal.calibration import MATERIAL_PICK  # noqa: E402
from dem_cal.results import results_frame  # noqa: E402
from dem_cal.study import Study  # noqa: E402
from dem_cal.units import engineering, scale_for  # noqa: E402
from surrogates import SCALE_NAMES  # noqa: E402

PANEL_IN = 3.2   # width of one panel, inches
MAX_COLUMNS = 3  # panels per row: a figure stays within the page (~1000 px at 110 dpi)
_TEMPLATES = jinja2.Environment(loader=jinja2.FileSystemLoader(Path(__file__).with_name("templates")),
                                autoescape=True, trim_blocks=True, lstrip_blocks=True)


class _Figures:
    def __init__(self, folder: Path):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        self.parts: list[dict] = []

    def add(self, fig, name: str, caption: str) -> None:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")  # drawn once: the page and the file
        plt.close(fig)
        png = buf.getvalue()
        (self.folder / f"{name}.png").write_bytes(png)
        self.parts.append({"figure": base64.b64encode(png).decode(), "caption": caption, "name": name})

    def take(self) -> list[dict]:
        """The figures added since the last call, as blocks of the template."""
        parts, self.parts = self.parts, []
        return parts


def _panels(n: int, height: float = 3.0, width: float = PANEL_IN):
    """A figure of ``n`` panels, at most MAX_COLUMNS a row; the unused ones hidden."""
    cols = max(1, min(n, MAX_COLUMNS))
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _text(words: str) -> dict:
    return {"text": words}


def _in_units(study: Study, frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with every column of a known SI quantity scaled to engineering units, the unit in its header."""
    out = frame.copy()
    for column in frame.columns:
        unit = study.unit_of(str(column).split("@")[0])  # a response at a condition: the response's unit
        values = pd.to_numeric(frame[column], errors="coerce")
        if unit in ("-", "") or values.isna().all():
            continue
        factor, shown = scale_for(unit, float(values.abs().median()))
        out[column] = values * factor
        out = out.rename(columns={column: f"{column} [{shown}]"})
    return out


def _table(frame: pd.DataFrame, folded: str | None = None) -> dict:
    return {"table": frame.to_html(index=False, float_format=lambda v: f"{v:.4g}", na_rep="", border=0,
                                   classes="t"), "folded": folded}


def _axis_scale(study: Study, name: str, values) -> tuple[float, str]:
    """(factor, label) of an axis of quantity ``name``: engineering units in the label, never an offset."""
    unit = study.unit_of(name)
    factor, shown = scale_for(unit, float(np.nanmedian(np.abs(np.asarray(values, float)))))
    return factor, f"{name} [{shown}]" if shown not in ("-", "") else name


def _effects(fig_set: _Figures, screen: dict) -> None:
    """Pareto chart of the standardised effects per response and condition, with the significance line."""
    cases = [(r, c, res) for r, v in screen["responses"].items() for c, res in v["conditions"].items()
             if "standardized" in res]
    if not cases:
        return
    names = list(cases[0][2]["effects"])
    fig, axes = _panels(len(cases), height=0.9 + 0.28 * len(names))
    for ax, (response, condition, res) in zip(axes, cases):
        t = np.abs(np.nan_to_num(np.array(res["standardized"], float), posinf=1e6))
        order = np.argsort(t)
        ax.barh([names[i] for i in order], t[order],
                color=["tab:red" if names[i] in res["active"] else "tab:gray" for i in order])
        ax.axvline(res["critical"], ls="--", c="k", lw=0.8)
        ax.set_title(f"{response}@{condition}\n({res['method']}; line: significance)", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("|standardised effect|", fontsize=7)
    fig.tight_layout()
    fig_set.add(fig, "screen_effects", "Screening: Pareto chart of the standardised main effects (t ratios) per "
                "response and condition; red: active, dashed: the significance line at the study's level")


def _parity(fig_set: _Figures, study: Study, fitted: dict, keys: list[str]) -> None:
    fig, axes = _panels(len(keys), height=3.0)
    for ax, key in zip(axes, keys):
        m = fitted["models"][key]
        obs, fit, loo = map(np.asarray, (m["observed"], m["fitted"], m["loo_prediction"]))
        factor, label = _axis_scale(study, key.split("@")[0], obs)
        ax.scatter(obs * factor, fit * factor, s=14, label="fitted")
        ax.scatter(obs * factor, loo * factor, s=14, marker="x", label="leave-one-out")
        lo, hi = min(obs.min(), fit.min()) * factor, max(obs.max(), fit.max()) * factor
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.7)
        ax.set_title(f"{key}\nR2={m.get('r2', np.nan):.3f} Q2={m.get('q2', np.nan):.3f}", fontsize=7)
        ax.set_xlabel(f"YADE {label}", fontsize=7)
        ax.set_ylabel("surrogate", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig_set.add(fig, "surrogate_parity", "Surrogates: predicted against simulated, fitted and leave-one-out")


def _log_ticks(axis, values) -> None:
    """A log axis with four plain-number ticks (no 6x10^0 labels)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator

    (axis.axes.set_xscale if axis is axis.axes.xaxis else axis.axes.set_yscale)("log")
    ticks = [float(f"{v:.2g}") for v in np.geomspace(min(values), max(values), 4)]
    axis.set_major_locator(FixedLocator(ticks))
    axis.set_major_formatter(lambda v, _: f"{v:g}")
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def _congruence_map(fig_set: _Figures, study: Study, cal: dict) -> None:
    """Each target's surrogate over the slice the calibration stored, with the lab value, its +-Delta band
    and the congruent region (every target within Delta) shaded; the picks marked."""
    m = cal.get("map")
    if not m or not m["targets"]:
        return
    along = m["factors"]
    axis = {n: _axis_scale(study, n, m["values"][n]) for n in along}
    fig, axes = _panels(len(m["targets"]), height=3.0, width=3.6)
    inside = np.asarray(m["congruent"], float)
    for ax, (key, t) in zip(axes, m["targets"].items()):
        y = np.asarray(t["predicted"], float)
        factor, label = _axis_scale(study, key.split("@")[0], [t["y_ref"]])
        band = [(t["y_ref"] - t["delta"]) * factor, (t["y_ref"] + t["delta"]) * factor]
        xs = np.asarray(m["values"][along[0]]) * axis[along[0]][0]
        if len(along) == 1:
            ax.plot(xs, y * factor)
            ax.axhspan(*band, color="tab:green", alpha=0.2, label="lab +- Delta")
            ax.axhline(t["y_ref"] * factor, color="tab:green", lw=1)
            if inside.any():
                ax.fill_between(xs, 0, 1, where=inside > 0.5, transform=ax.get_xaxis_transform(),
                                color="tab:blue", alpha=0.12, label="all targets within Delta")
            ax.set_ylabel(label, fontsize=7)
            for pick, (px,) in m["picks"].items():
                ax.axvline(px * axis[along[0]][0], color="k", lw=0.6, ls=":")
        else:
            ys = np.asarray(m["values"][along[1]]) * axis[along[1]][0]
            cs = ax.contourf(xs, ys, y * factor, levels=12, cmap="viridis")
            bar = fig.colorbar(cs, ax=ax)
            bar.ax.tick_params(labelsize=6)
            bar.set_label(label, fontsize=6)
            bar.formatter.set_useOffset(False)
            ax.contour(xs, ys, y * factor, levels=band, colors="w", linestyles="--", linewidths=1)
            ax.contour(xs, ys, y * factor, levels=[t["y_ref"] * factor], colors="w", linewidths=1.2)
            if 0 < inside.sum() < inside.size:
                ax.contourf(xs, ys, inside, levels=[0.5, 1.5], colors="none", hatches=["////"])
                ax.contour(xs, ys, inside, levels=[0.5], colors="r", linewidths=1.2)
            for (pick, (px, py)), marker in zip(m["picks"].items(), "*osdP^v"):
                ax.plot(px * axis[along[0]][0], py * axis[along[1]][0], marker, color="k", mfc="w", ms=6,
                        label=pick)
            ax.set_ylabel(axis[along[1]][1], fontsize=7)
            if m["log"].get(along[1]):
                _log_ticks(ax.yaxis, ys)
        if m["log"].get(along[0]):
            _log_ticks(ax.xaxis, xs)
        if ax is axes[0]:
            ax.legend(fontsize=5, loc="best", framealpha=0.7)
        ax.set_xlabel(axis[along[0]][1], fontsize=7)
        ax.set_title(f"{key}: lab {engineering(t['y_ref'], study.unit_of(key.split('@')[0]))} "
                     f"+- {engineering(t['delta'], study.unit_of(key.split('@')[0]), like=t['y_ref'])}", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    others = ", ".join(f"{n} = {engineering(v, study.unit_of(n))}" for n, v in m["at"].items() if n not in along)
    fig_set.add(fig, "congruence_map", "Surrogates over the calibration's slice through the robust pick"
                + (f" ({others})" if others else "") + ": solid white, the lab value; dashed, +- Delta; hatched "
                "inside red, where every calibrated target is within its Delta; stars, the picks")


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


def _verification(fig_set: _Figures, study: Study, val: dict) -> None:
    first = next(iter(val["points"].values()))
    keys = list(first["checks"])
    fig, axes = _panels(len(keys), height=3.0)
    for ax, key in zip(axes, keys):
        factor, label = _axis_scale(study, key.split("@")[0], [first["checks"][key]["y_ref"]])
        for i, (pick, res) in enumerate(val["points"].items()):
            c = res["checks"][key]
            ax.axhspan((c["y_ref"] - c["delta"]) * factor, (c["y_ref"] + c["delta"]) * factor, color="tab:green",
                       alpha=0.15)
            ax.axhline(c["y_ref"] * factor, color="tab:green", lw=1)
            ax.scatter([i] * len(c["y_sim_runs"]), np.asarray(c["y_sim_runs"], float) * factor, color="tab:blue",
                       s=16)
            if c["predicted"] is not None:
                ax.scatter([i], [c["predicted"] * factor], marker="x", color="tab:red", s=40)
        ax.set_xticks(range(len(val["points"])), list(val["points"]), fontsize=6)
        ax.set_ylabel(label, fontsize=7)
        ax.set_title(f"{key}\n(band: lab +- Delta; x: surrogate)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    fig_set.add(fig, "verification", "Verification: YADE runs (dots) at the picked points against the lab "
                "targets")


def _predicted_measured(fig_set: _Figures, study: Study, val: dict) -> None:
    """Per response: YADE at each pick against the lab at every condition (calibrated on: filled, held out: open)."""
    checks = [(pick, key, c) for pick, res in val["points"].items() for key, c in res["checks"].items()]
    if not any(c.get("held_out") for _, _, c in checks):
        return
    responses = list(dict.fromkeys(key.split("@")[0] for _, key, _ in checks))
    fig, axes = _panels(len(responses), height=3.2, width=3.4)
    for ax, response in zip(axes, responses):
        mine = [(pick, key, c) for pick, key, c in checks if key.split("@")[0] == response]
        factor, label = _axis_scale(study, response, [c["y_ref"] for _, _, c in mine])
        lo = min(min(c["y_ref"] - c["delta"], c["y_sim_mean"]) for _, _, c in mine) * factor
        hi = max(max(c["y_ref"] + c["delta"], c["y_sim_mean"]) for _, _, c in mine) * factor
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=1)
        for pick, key, c in mine:
            ax.errorbar([c["y_ref"] * factor], [c["y_sim_mean"] * factor], xerr=[c["delta"] * factor], fmt="o",
                        capsize=2, ms=5, mfc="none" if c.get("held_out") else "tab:blue", color="tab:blue")
            ax.annotate(key.split("@")[1], (c["y_ref"] * factor, c["y_sim_mean"] * factor), fontsize=6)
        ax.set_xlabel(f"lab {label}", fontsize=7)
        ax.set_ylabel("YADE (verification)", fontsize=7)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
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
    fig, axes = _panels(len(plots), height=3.2, width=3.6)
    plotted = False
    for _, r in rows.iterrows():
        path = run_dir_of(study, r.run_id) / "series.csv"
        if not path.exists():
            continue
        s = pd.read_csv(path)
        for ax, (name, (x, y, *group)) in zip(axes, plots.items()):
            part = s[s.series == name] if "series" in s.columns else s
            if part.empty or x not in part or y not in part:
                continue
            label = f"{r.point_kind} {r.condition} rep {r.replicate}"
            (fx, lx), (fy, ly) = _axis_scale(study, x, part[x]), _axis_scale(study, y, part[y])
            pieces = [g for _, g in part.groupby(group[0])] if group and group[0] in part else [part]
            color = None
            for piece in pieces:  # one line per group (e.g. per rock), one colour per run
                color = ax.plot(piece[x] * fx, piece[y] * fy, lw=1, color=color, label=label)[0].get_color()
                label = None
            ax.set_xlabel(lx, fontsize=7)
            ax.set_ylabel(ly, fontsize=7)
            ax.set_title(name, fontsize=7)
            plotted = True
    if plotted:
        for ax in axes:
            if len(rows) <= 8:
                ax.legend(fontsize=5)
            ax.tick_params(labelsize=6)
        fig.tight_layout()
        fig_set.add(fig, name_of_figure, caption)
    else:
        plt.close(fig)


def _pure_error_text(m: dict) -> str:
    """The scatter between replicated runs as the fit stored it: a CV on ln y, else in the response's unit."""
    sigma, dof = m.get("pure_error_sigma"), m.get("pure_error_dof") or 0
    if sigma is None or dof < 1 or not np.isfinite(sigma):
        return "-"
    if m.get("transform") == "log":
        return f"{100 * sigma:.1f} % ({dof})"
    return f"{sigma:.3g}{' on logit y' if m.get('transform') == 'logit' else ''} ({dof})"


SNAPSHOT_FRAGMENT_COLOURS = 12  # up to this many fragments are told apart by colour; more are coloured by size


def _snapshots(fig_set: _Figures, study: Study, rows: pd.DataFrame) -> None:
    """The particles at the end of the first run of each scene (its ``particles`` series): a section when
    the scene declares one (``snapshot`` in its JSON: the section's normal axis and thickness as a
    fraction of the assembly's extent), else everything seen along the axis the assembly is thinnest in.
    Coloured by fragment when the bonds left 2 to 12 fragments, by piece size (fragment or clump) when
    there are more pieces, else by broken bonds (bonded rock), else by radius."""
    from matplotlib.collections import EllipseCollection

    for scene in study.scenes:
        for _, r in rows[[study.scene_of(c) is scene for c in rows.condition]].iterrows():
            path = run_dir_of(study, r.run_id) / "series.csv"
            s = pd.read_csv(path) if path.exists() else pd.DataFrame()
            part = s[s.series == "particles"] if "series" in s else s
            if len(part):
                break
        else:
            continue
        xyz = part[["x_m", "y_m", "z_m"]].to_numpy(float)
        section = scene.snapshot.get("section_normal")
        if section:
            normal = "xyz".index(section)
            middle, half = np.median(xyz[:, normal]), 0.5 * scene.snapshot["thickness_fraction"] * np.ptp(xyz[:, normal])
            keep = np.abs(xyz[:, normal] - middle) <= half
            part, xyz = part[keep], xyz[keep]
            shown = [k for k in range(3) if k != normal]
            view = f"a section {1e3 * 2 * half:.0f} mm thick normal to {section}"
        else:
            shown = sorted(np.argsort(np.ptp(xyz, axis=0))[1:])  # drop the thinnest axis
            view = f"seen along {'xyz'[3 - sum(shown)]}"
        fragments = part.fragment[part.fragment >= 0]
        sizes = fragments.value_counts()
        pieces = (sizes >= 5).sum() + part.clump[(part.clump >= 0) & (part.fragment < 0)].nunique()
        if pieces > SNAPSHOT_FRAGMENT_COLOURS and "piece_size_m" in part:
            value, label, cmap = part.piece_size_m.to_numpy(float) * 1e3, "piece size [mm]", "viridis"
        elif (sizes >= 5).sum() >= 2:
            big = {f: k for k, f in enumerate(sizes[sizes >= 5].index)}
            value, label, cmap = part.fragment.map(lambda f: big.get(f, -1)).to_numpy(float), "fragment", "tab20"
        elif len(fragments):
            value, label, cmap = part.broken_bonds.to_numpy(float), "broken bonds of the sphere", "inferno_r"
        else:
            value, label, cmap = part.radius_m.to_numpy(float) * 1e3, "radius [mm]", "viridis"
        order = np.argsort(xyz[:, 3 - sum(shown)])  # far spheres first, near ones drawn over them
        fig, ax = plt.subplots(figsize=(5.0, 4.2))
        d = 2e3 * part.radius_m.to_numpy(float)[order]
        circles = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=1e3 * xyz[order][:, shown],
                                    offset_transform=ax.transData, cmap=cmap, edgecolors="0.3", linewidths=0.2)
        circles.set_array(value[order])
        ax.add_collection(circles)
        ax.autoscale_view()
        ax.set_aspect("equal")
        bar = fig.colorbar(circles, ax=ax)
        bar.set_label(label, fontsize=7)
        bar.ax.tick_params(labelsize=6)
        ax.set_xlabel(f"{'xyz'[shown[0]]} [mm]", fontsize=7)
        ax.set_ylabel(f"{'xyz'[shown[1]]} [mm]", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_title(f"{scene.name}: {r.run_id} ({r.condition}, rep {r.replicate}), end of run", fontsize=7)
        fig_set.add(fig, f"particles_{scene.name}", f"The particles of a verification run of {scene.name} at its "
                    f"end, {view}, coloured by {label}")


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
        fig, axes = _panels(len(pieces), height=3.2, width=4.0)
        factor, label = _axis_scale(study, value, part[value])
        for ax, (key, piece) in zip(axes, pieces):
            grid = piece.pivot_table(index=y, columns=x, values=value)
            mesh = ax.pcolormesh(grid.columns, grid.index, grid.to_numpy() * factor, shading="nearest")
            bar = fig.colorbar(mesh, ax=ax)
            bar.ax.tick_params(labelsize=6)
            bar.set_label(label, fontsize=6)
            ax.set_xlabel(x, fontsize=7)
            ax.set_ylabel(y, fontsize=7)
            ax.set_title(f"{value}, {group[0]} {key}" if group else value, fontsize=7)
            ax.tick_params(labelsize=6)
        fig.tight_layout()
        fig_set.add(fig, f"map_{name}", f"{name} of run {row.run_id} ({row.point_kind}, {row.condition})")


BEVERLOO_PUBLISHED = "C = 0.55-0.65, k = 1-2 for spheres through circular orifices (secondary quotations)"


def _beverloo(fig_set: _Figures, table: pd.DataFrame) -> list[dict]:
    if table.empty or "C" not in table:
        return [_text("no design point has finished runs at three or more outlet sizes")]
    fig, ax = plt.subplots(figsize=(4.8, 3.4))
    for _, r in table.dropna(subset=["C"]).iterrows():
        line = ax.plot(np.array(r["_curve_outlet_m"]) * 1e3, np.array(r["_curve_kg_s"]) * 1e3, lw=1)[0]
        ax.scatter(np.array(r["_outlet_m"]) * 1e3, np.array(r["_mass_flow_kg_s"]) * 1e3, color=line.get_color(),
                   s=14, label=f"{r['plan']}:{r['point']} C={r['C']:.2f} k={r['k']:.2f}")
    ax.set_xlabel("outlet size, mm", fontsize=8)
    ax.set_ylabel("mass flow rate, g/s", fontsize=8)
    ax.legend(fontsize=6)
    fig_set.add(fig, "beverloo", "Beverloo fits over the outlet sweep")
    shown = table[[c for c in table.columns if not c.startswith("_")]]
    return fig_set.take() + [_table(shown), _text(f"Published: {BEVERLOO_PUBLISHED}. A slot outlet uses the "
                                                  "exponent 1.5 with the slot length; its C is not the circular C.")]


def _size_effect(fig_set: _Figures, study: Study, table: pd.DataFrame) -> list[dict]:
    spec = study.raw["report"]["size_effect"]
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.3))
    size_mm = table["size m"] * 1e3
    per_newton_mpa = table["strength per N Pa"] / 1e6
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


def _expectations(fig_set: _Figures, study: Study, frame: pd.DataFrame, table: pd.DataFrame) -> list[dict]:
    """The expectation table and its figure, then the design runs' series and the first run's maps."""
    specs = study.raw["report"]["expectations"]
    fig, axes = _panels(len(specs))
    ok = frame[(frame.status == "ok") & ~frame.plan.str.startswith("@")] if len(frame) else frame
    for ax, spec, (_, row) in zip(axes, specs, table.iterrows()):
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



def _summary(study: Study, cal: dict | None, val: dict | None, stages: list[str]) -> dict:
    """What the page says first: per pick its verdict, probability, targets, parameters and next step."""
    if not cal and not (val and not study.factors):
        missing = [s for s in ("screen", "fit", "calibrate") if s not in stages]
        return {"stage": "run " + ", ".join(f"`dem-cal {s}`" for s in missing) if missing else "nothing stored",
                "picks": []}
    if not study.factors:  # a material card's rock, verified: no surrogate, its values are the fixed ones
        cal = {"picks": {MATERIAL_PICK: {"natural": study.fixed, "predicted": {}, "probability": None,
                                         "probability_per_target": {}}},
               "targets": {}, "identifiability": {"words": "the card's rock: nothing calibrated here"}}
    units = study.unit_of
    picks = []
    verified = (val or {}).get("points", {})
    for name in (list(verified) or list(cal["picks"])):
        p = cal["picks"][name]
        point = verified.get(name)
        rows = []
        keys = list(point["checks"]) if point else list(p["predicted"])
        for key in keys:
            unit = units(key.split("@")[0])
            c = point["checks"][key] if point else {}
            p_key = p["probability_per_target"].get(key)
            rows.append({"key": key, "held_out": c.get("held_out", False),
                         "lab": engineering(c.get("y_ref", cal["targets"].get(key)), unit),
                         "delta": engineering(c.get("delta"), unit, like=c.get("y_ref")),
                         "yade": engineering(c.get("y_sim_mean"), unit, like=c.get("y_ref")),
                         "runs": ", ".join(engineering(v, unit, like=c.get("y_ref")) for v in c.get("y_sim_runs", [])),
                         "surrogate": engineering(p["predicted"].get(key), unit, like=c.get("y_ref")),
                         "eps": f"{c['eps']:.3f}" if c.get("eps") is not None else "",
                         "p": f"{p_key:.2f}" if p_key is not None else "",
                         "within": ("yes" if c["congruent"] else "no") if point else "not verified"})
        verdict = ("congruent" if point["congruent"] else "NOT congruent") if point else "not verified"
        picks.append({"name": name, "verdict": verdict, "congruent": bool(point and point["congruent"]),
                      "probability": f"{p['probability']:.2f}" if p["probability"] is not None else "-",
                      "replicates": study.calibration["replicates"] if point else None, "targets": rows,
                      "parameters": [(n, engineering(v, units(n))) for n, v in p["natural"].items()],
                      "next_step": point.get("next_step") if point else "verify it: `dem-cal validate`"})
    return {"stage": "calibrated", "picks": picks, "identifiability": cal["identifiability"]["words"]}


def report(study: Study) -> Path:
    """Write ``<study_dir>/report/report.html`` from what the store holds; stages not run are said so."""
    folder = study.study_dir / "report"
    figs = _Figures(folder)
    with study.store() as store:
        screen, fitted = store.analysis("screen"), store.analysis("fit")
        cal, val = store.analysis("calibrate"), store.analysis("validate")
        tables = store.analysis("tables") or {}
        plans = store.plans()
    stages = [n for n, a in (("screen", screen), ("fit", fitted), ("calibrate", cal), ("validate", val)) if a]
    frame = results_frame(study)
    sections = [_design_section(study, frame, plans), _screening_section(figs, screen),
                *_table_sections(figs, study, frame, tables), _surrogate_section(figs, study, fitted),
                _calibration_section(figs, study, cal), _verification_section(figs, study, frame, val)]
    path = folder / "report.html"
    path.write_text(_TEMPLATES.get_template("report.html.j2").render(
        title=f"dem-cal report: {study.name}", scenes=", ".join(s.name for s in study.scenes),
        fidelity=study.fidelity, jobs=len(frame), finished=int((frame.status == "ok").sum()) if len(frame) else 0,
        summary=_summary(study, cal, val, stages), sections=sections))
    return path


def _design_section(study: Study, frame: pd.DataFrame, plans: list[dict]) -> dict:
    design = [_table(pd.DataFrame([{"plan": p["plan"], "family": p["family"], "factors": ", ".join(p["factors"]),
                                    "runs": int((frame.plan == p["plan"]).sum()) if len(frame) else 0}
                                   for p in plans]))]
    if len(frame):
        cols = ["plan", "point", "point_kind", "condition", "replicate", "status", "failure_class"] + \
               [f.name for f in study.factors] + study.responses + ["wall_time_s"]
        design.append(_table(_in_units(study, frame[cols]), folded=f"all {len(frame)} jobs"))
    return {"title": "Design and responses", "blocks": design}


def _screening_section(figs: _Figures, screen: dict | None) -> dict:
    blocks = []
    if screen:
        _effects(figs, screen)
        blocks = figs.take() + [_table(pd.DataFrame([{"response": r, "active factors": ", ".join(v["active"])}
                                                     for r, v in screen["responses"].items()]))]
    return {"title": "Screening", "blocks": blocks or [_text("not run (dem-cal screen)")]}


def _table_sections(figs: _Figures, study: Study, frame: pd.DataFrame, tables: dict) -> list[dict]:
    """The scene-specific tables the study's report section asks for, as the tabulate stage stored them."""
    sections = []
    extra = study.raw.get("report") or {}
    for key, title in (("beverloo", "Beverloo"), ("expectations", "Expectations"), ("size_effect", "Size effect")):
        if not extra.get(key):
            continue
        if key not in tables:
            sections.append({"title": title, "blocks": [_text("not tabulated (dem-cal report tabulates first)")]})
            continue
        table = pd.DataFrame(tables[key])
        blocks = (_beverloo(figs, table) if key == "beverloo" else _size_effect(figs, study, table)
                  if key == "size_effect" else _expectations(figs, study, frame, table))
        sections.append({"title": title, "blocks": blocks})
    return sections


def _surrogate_section(figs: _Figures, study: Study, fitted: dict | None) -> dict:
    if not fitted:
        return {"title": "Surrogates", "blocks": [_text("not run (dem-cal fit)")]}
    quality = pd.DataFrame([{"model": k, "runs": m["runs"], "terms": len(m.get("terms", [])) or None,
                             "fitted on": SCALE_NAMES.get(m.get("transform"), "y"),
                             "R2": m.get("r2"), "adj R2": m.get("adj_r2"), "Q2": m.get("q2"),
                             "RMSE": m.get("rmse"), "CV RMSE": m.get("cv_rmse"),
                             "Kriging Q2": m.get("kriging_q2"),
                             "lack-of-fit p": (m.get("lack_of_fit") or {}).get("p_value"),
                             "run scatter (pure error, dof)": _pure_error_text(m)}
                            for k, m in fitted["models"].items()])
    blocks = [_table(quality)]
    sobol = pd.DataFrame([{"model": k, **{f"S1 {f}": v for f, v in m["sobol"].get("S1", {}).items()},
                           **{f"ST {f}": v for f, v in m["sobol"].get("ST", {}).items()}}
                          for k, m in fitted["models"].items() if "sobol" in m])
    if len(sobol):
        blocks += [_text("Sobol indices on the surrogates (SALib, coded box): first order S1, total ST"),
                   _table(sobol)]
    keys = [k for k in fitted["models"] if any(k.startswith(t.response + "@") for t in study.targets)] or \
        list(fitted["models"])[:3]
    _parity(figs, study, fitted, keys)
    return {"title": "Surrogates", "blocks": blocks + figs.take()}


def _calibration_section(figs: _Figures, study: Study, cal: dict | None) -> dict:
    if not cal:
        return {"title": "Calibration", "blocks": [_text("not run (dem-cal calibrate)")]}
    _congruence_map(figs, study, cal)
    _fronts(figs, cal)
    picks = pd.DataFrame([{"pick": k, "f1": p["f1"], "P(congruent)": p["probability"], **p["natural"],
                           **p["predicted"]} for k, p in cal["picks"].items()])
    ident = cal["identifiability"]
    return {"title": "Calibration", "blocks": figs.take() + [
        _table(_in_units(study, picks)),
        _text(f"Identifiability: {ident['words']}. Local sensitivity at the robust pick: "
              f"rank {ident['rank']} of {len(cal['factors'])}, condition number "
              f"{ident['condition']:.3g}; of {ident['sampled']} sampled points {ident['congruent_share']:.1%} "
              f"meet every target on the surrogates' predictions and {ident['plausible_share']:.1%} are ruled "
              "out by none, given the surrogates' uncertainty (the plausible set)."),
        _table(pd.DataFrame([{"factor": n, "share of its range the plausible set spans": v,
                              "pinned": n in ident["pinned"]} for n, v in ident["span"].items()]))]}


def _verification_section(figs: _Figures, study: Study, frame: pd.DataFrame, val: dict | None) -> dict:
    if not val:
        return {"title": "Verification", "blocks": [_text("not run (dem-cal validate)")]}
    _verification(figs, study, val)
    _predicted_measured(figs, study, val)
    checked = frame[(frame.plan == VALIDATE_PLAN) & (frame.status == "ok")]
    _curves(figs, study, checked, "Series of the verification runs")
    _snapshots(figs, study, checked)
    if len(checked):
        _maps(figs, study, checked.iloc[0])
    blocks = figs.take()
    if val.get("rounds"):
        blocks += [_text(f"Sequential rounds: {len(val['rounds'])}, {val['round_runs']} runs"),
                   _table(pd.DataFrame([{"round": r["round"], "points": r["points"], "runs": r["runs"],
                                         **{f"P {k}": v for k, v in r["probability"].items()},
                                         **{f"congruent {k}": v for k, v in r["congruent"].items()}}
                                        for r in val["rounds"]]))]
    verdict = ", ".join(f"{k}: {'congruent' if v else 'NOT congruent'}" for k, v in val["congruent"].items())
    blocks.append(_text(f"Pragmatic congruence |y_ref - y_sim| <= Delta (calibration targets): {verdict}"))
    for pick, res in val["points"].items():
        held = res.get("held_out_congruent") or {}
        if held:
            blocks.append(_text(f"Held-out predictions ({pick}): {sum(held.values())} of {len(held)} "
                                "congruent: " + ", ".join(f"{k} {'yes' if v else 'no'}" for k, v in held.items())))
    return {"title": "Verification", "blocks": blocks}
