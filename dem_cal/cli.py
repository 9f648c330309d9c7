"""The ``dem-cal`` command: parse options, call one stage function, format its result.

Exit codes: 0 success; 1 some runs failed (the batch still completed) or an
unexpected error; 2 invalid study file or input; 3 YADE missing; 4 the study
is busy with another ``dem-cal run``; 5 a surrogate failed the Q² gate (every code in ``dem_cal.errors``).
"""
from __future__ import annotations

import importlib.util
import json
import sys
import time
import warnings
from functools import wraps
from pathlib import Path

import click

from dem_cal.errors import EXIT_RUNS_FAILED, DemCalError, DeprecatedName
from dem_cal.scenes import available_scenes, load_scene


def _lazy(name: str):
    """A stage module that loads on first attribute access (the standard library's LazyLoader recipe): a
    command pays only for the stages it runs, and ``--help`` for none (pandas, scikit-learn, pymoo)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


analysis, batch, calibration, cards, executors, pipeline, planning, report_mod, results, study_mod, tables, trying = (
    _lazy(f"dem_cal.{m}") for m in ("analysis", "batch", "calibration", "cards", "executors", "pipeline", "planning",
                                    "report", "results", "study", "tables", "trying"))



def _reported(fn):
    """Turn dem-cal errors into one paragraph on stderr and their exit code."""

    @wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DemCalError as exc:
            click.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("interrupted: running YADE processes were stopped; `dem-cal run` resumes.", err=True)
            sys.exit(130)

    return wrapper


study_arg = click.argument("study_file", type=click.Path(dir_okay=False, path_type=Path))
study_dir_opt = click.option("--study-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
                             help="Store and run directories (default: from the study file).")
_executor = click.option("--executor", default=None, metavar="KIND",
                         help="Override the study's executor: local, dask (a LocalCluster), dask:tls://HOST:PORT or "
                              "dask:tcp://HOST:PORT on loopback (a running scheduler), slurm or pbs.")
_dashboard = click.option("--dashboard", is_flag=True, help="Dask executors: start the dashboard (on 127.0.0.1).")


def executor_opt(fn):
    return _executor(_dashboard(fn))


def study_command(name: str):
    """Register a stage command: STUDY_FILE and --study-dir, errors reported, the study loaded once."""

    def register(fn):
        @wraps(fn)
        def callback(study_file: Path, study_dir: Path | None, executor: str | None, dashboard: bool, **options):
            study = executors.with_executor(study_mod.load_study(study_file, study_dir), executor, dashboard)
            return fn(study, **options)

        return main.command(name)(study_arg(study_dir_opt(executor_opt(_reported(callback)))))

    return register


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="dem-cal")
def main() -> None:
    """Calibrate DEM rock models with batches of YADE simulations.

    Stages, each reading the study file and the store: plan -> run -> status/export.
    """
    warnings.showwarning = _show_warning


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A deprecated name as one line a user reads; other warnings as Python shows them."""
    if issubclass(category, DeprecatedName):
        click.echo(f"dem-cal: deprecated name: {message}", err=True)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


@study_command("plan")
def plan_cmd(st: study_mod.Study) -> None:
    """Build the design plans of STUDY_FILE and write them to the store."""
    _show_plan(st, planning.plan(st))


def _show_plan(st: study_mod.Study, res) -> None:
    for name, n in res.plans.items():
        info = res.info[name]
        extra = {k: info[k] for k in ("resolution", "alpha", "defining_relation", "centered_discrepancy") if k in info}
        click.echo(f"plan {name}: {n} design points {json.dumps(extra) if extra else ''}")
    held = len(st.conditions) - len(st.design_conditions)
    click.echo(f"{res.jobs} jobs ({len(st.design_conditions)} conditions x {st.replicates} replicates"
               f"{f'; {held} held out for the verification' if held else ''}), "
               f"{res.runs} distinct runs; store: {st.study_dir / 'store.sqlite'}")


def _progress_printer():
    """A progress bar on a terminal; elsewhere (nohup, CI, a pipe) one line per finished run with the time
    left, so that a log shows a batch moving."""
    state = {"bar": None, "done": 0, "failed": 0, "todo": 0, "t0": 0.0}

    def on_event(kind: str, data: dict) -> None:
        if kind == "start":
            click.echo(f"{data['total']} runs: {data['skipped']} already done, {data['ingested']} recovered "
                       f"from run directories, {data['todo']} to run on {data['jobs']} parallel jobs")
            if data.get("dashboard"):
                click.echo(f"Dask dashboard: {data['dashboard']}")
            state.update(todo=data["todo"], done=0, failed=0, t0=time.monotonic())
            if state["bar"]:  # the next batch of a pipeline
                state["bar"].__exit__(None, None, None)
                state["bar"] = None
            if data["todo"] and sys.stderr.isatty():
                state["bar"] = click.progressbar(length=data["todo"], label="running", show_eta=True,
                                                 show_pos=True, file=sys.stderr)
                state["bar"].__enter__()
        elif kind == "done":
            state["done"] += 1
            if data["status"] != "ok":
                state["failed"] += 1
                click.echo(f"\n  run {data['run_id']} failed ({data['failure_class']}): "
                           f"{(data['reason'] or '').strip().splitlines()[-1][:200] if data['reason'] else ''}",
                           err=True)
            if state["bar"]:
                state["bar"].update(1)
            else:
                elapsed = time.monotonic() - state["t0"]
                left = elapsed / state["done"] * (state["todo"] - state["done"])
                click.echo(f"  {state['done']}/{state['todo']} runs finished, {state['failed']} failed "
                           f"({data['run_id']} {data['status']}), "
                           f"{elapsed:.0f} s so far, about {left:.0f} s left", err=True)
        elif kind == "retry":
            click.echo(f"\n  run {data['run_id']} {data['failure_class']}: retrying", err=True)

    def close() -> None:
        if state["bar"]:
            state["bar"].__exit__(None, None, None)

    return on_event, close


@study_command("run")
@click.option("--plan", "plans", multiple=True, help="Only this plan (repeatable; default: all).")
@click.option("--retry-failed", is_flag=True, help="Run failed runs again too.")
@click.option("--wait", is_flag=True, help="Queue behind another `dem-cal run` of this study instead of refusing.")
def run_cmd(st: study_mod.Study, plans: tuple[str, ...], retry_failed: bool, wait: bool) -> None:
    """Run every missing YADE run of STUDY_FILE (resumes after a kill)."""
    unknown = [p for p in plans if p not in {x["name"] for x in st.plans}]
    if unknown:
        raise study_mod.StudyError(str(st.path), "plans", f"no plan named {unknown[0]!r}.")
    on_event, close = _progress_printer()
    try:
        res = batch.run(st, plans=list(plans) or None, retry_failed=retry_failed, wait=wait, on_event=on_event)
    finally:
        close()
    _show_run(st, res)
    if res.failed:
        sys.exit(EXIT_RUNS_FAILED)


def _show_run(st: study_mod.Study, res) -> None:
    click.echo(f"done in {res.wall_time_s:.1f} s: {res.ok} ok, {res.failed} failed, {res.retried} retries, "
               f"{res.skipped} skipped, {res.ingested} recovered")


@study_command("status")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def status_cmd(st: study_mod.Study, as_json: bool) -> None:
    """Counts of runs by state and a table of the jobs of STUDY_FILE."""
    s = results.status(st)
    if as_json:
        runs = [{k: None if isinstance(v, float) and v != v else v for k, v in row.items()} for row in s.rows]
        click.echo(json.dumps({"counts": s.counts, "runs": runs}, indent=1, default=_json_value))
        return
    click.echo("  ".join(f"{k}: {v}" for k, v in s.counts.items()))
    if not s.rows:
        click.echo("no plan yet: run `dem-cal plan`")
        return
    cols = ["plan", "point", "condition", "replicate", "run_id", "status", "failure_class", "wall_time_s"]
    cols += [r for r in st.responses[:3]]
    click.echo(_text_table(cols, [[row.get(c) for c in cols] for row in s.rows]))


def _json_value(v):
    """JSON for what ``json`` cannot write itself: numpy scalars as Python numbers."""
    return v.item() if hasattr(v, "item") else str(v)


def _text_table(columns: list[str], rows: list[list]) -> str:
    """Right-aligned columns, floats to 4 significant digits, missing values blank."""
    def cell(v):
        if v is None or (isinstance(v, float) and v != v):
            return ""
        return f"{v:.4g}" if isinstance(v, float) else str(v)

    cells = [columns] + [[cell(v) for v in row] for row in rows]
    widths = [max(len(r[k]) for r in cells) for k in range(len(columns))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in cells)


@study_command("export")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output file: .csv or .parquet for the results (required); the card's YAML file with "
                   "--material (default: <study_dir>/material_card.yaml).")
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default=None)
@click.option("--material", "pick", default=None, metavar="PICK",
              help="Write the material card of this verified pick instead (e.g. max_probability; `material` "
                   "for a study that verified a card).")
def export_cmd(st: study_mod.Study, output: Path | None, fmt: str | None, pick: str | None) -> None:
    """Write the design and the responses of STUDY_FILE as CSV or Parquet, or with --material the
    calibrated rock of a verified pick as a material card (YAML) for a YADE script or another study."""
    if pick is not None:
        click.echo(f"wrote {cards.write_card(st, pick, output)}")
        return
    if output is None:
        raise click.UsageError("give -o/--output FILE (.csv or .parquet), or --material PICK for a material card.")
    click.echo(f"wrote {results.export(st, output, fmt)}")


@study_command("screen")
def screen_cmd(st: study_mod.Study) -> None:
    """Main effects and active factors per response from the screening plan."""
    _show_screen(st, analysis.screen(st))


def _show_screen(st: study_mod.Study, res: dict) -> None:
    for response, r in res["responses"].items():
        methods = {c["method"] for c in r["conditions"].values()}
        click.echo(f"{response:28s} active: {', '.join(r['active']) or '-'}  ({'/'.join(sorted(methods))})")
    click.echo(f"active factors (union): {', '.join(res['active_union']) or '-'}"
               + (f" (added by min_active: {', '.join(res['added_by_min_active'])})" if res["added_by_min_active"] else ""))


@study_command("fit")
def fit_cmd(st: study_mod.Study) -> None:
    """Fit one surrogate per response and condition, with its quality numbers."""
    _show_fit(st, analysis.fit(st))


def _show_fit(st: study_mod.Study, res: dict) -> None:
    from surrogates import SCALE_NAMES  # loaded with the fit already
    for key, m in res["models"].items():
        fitted_on = SCALE_NAMES.get(m.get("transform"), "y")
        click.echo(f"{key:40s} runs {m['runs']:3d}  {fitted_on:7s}  R2 {m.get('r2', float('nan')):7.3f}  "
                   f"Q2 {m.get('q2', float('nan')):7.3f}  Kriging Q2 {m.get('kriging_q2', float('nan')):7.3f}")
    for why in res.get("skipped", []):
        click.echo(f"no surrogate for {why}", err=True)


@study_command("calibrate")
def calibrate_cmd(st: study_mod.Study) -> None:
    """Pareto sets of the calibration errors on the surrogates, and the picked points."""
    _show_calibrate(st, calibration.calibrate(st))


def _show_calibrate(st: study_mod.Study, res: dict) -> None:
    for name, pick in res["picks"].items():
        values = ", ".join(f"{k}={v:.4g}" for k, v in pick["natural"].items())
        click.echo(f"{name:15s} f1={pick['f1']:.4f}  P(congruent)={pick['probability']:.2f}  {values}")
    ident = res["identifiability"]
    click.echo(f"identifiability: {ident['words']} (sensitivity rank {ident['rank']} of {len(res['factors'])}, "
               f"condition {ident['condition']:.3g})")


@study_command("validate")
@click.option("--budget", type=click.IntRange(min=0), default=None,
              help="Most YADE runs the sequential rounds may add when no pick verifies congruent "
                   "(default: the study's calibration.budget; 0: verify once).")
def validate_cmd(st: study_mod.Study, budget: int | None = None) -> None:
    """Run YADE at the picked points (with replicates) and check pragmatic congruence; while no pick is
    congruent and the budget allows, add a batch of points where verification is most likely congruent."""
    on_event, close = _progress_printer()
    budget = st.calibration["budget"] if budget is None else budget
    try:
        res = calibration.sequential_validate(st, budget, on_event=on_event)
    finally:
        close()
    _show_validate(st, res)


def _show_validate(st: study_mod.Study, res: dict) -> None:
    for r in res["rounds"]:
        chance = ", ".join(f"{k} P={p:.2f}" for k, p in r["probability"].items())
        verdict = ", ".join(f"{k} {'congruent' if ok else 'NOT congruent'}" for k, ok in r["congruent"].items())
        click.echo(f"round {r['round']}: {r['points']} points, {r['runs']} runs; {chance}; {verdict}")
    for name, r in res["points"].items():
        click.echo(f"{name}: {'congruent' if r['congruent'] else 'NOT congruent'}")
        for key, c in r["checks"].items():
            tail = (f"held out: {'congruent' if c['congruent'] else 'NOT congruent'}" if c.get("held_out")
                    else f"surrogate {c['predicted']:.4g}" if c["predicted"] is not None else "")
            click.echo(f"  {key:40s} lab {c['y_ref']:.4g} +- {c['delta']:.3g}  YADE {c['y_sim_mean']:.4g}  {tail}")


@study_command("report")
def report_cmd(st: study_mod.Study) -> None:
    """Tabulate the scene tables the study asks for, then write the HTML report (figures embedded)."""
    _show_tables(st, tables.tabulate(st))
    click.echo(f"wrote {report_mod.report(st)}")


@main.command("all")
@study_arg
@study_dir_opt
@executor_opt
@_reported
def all_cmd(study_file: Path, study_dir: Path | None, executor: str | None, dashboard: bool) -> None:
    """Every stage in order (plan, run, screen, run the plans that need it, fit, calibrate, validate, report).

    Each stage resumes from the store, so rerunning `all` after a stop redoes nothing finished.
    """
    st = executors.with_executor(study_mod.load_study(study_file, study_dir), executor, dashboard)
    shows = {"plan": _show_plan, "run": _show_run, "screen": _show_screen, "fit": _show_fit,
             "calibrate": _show_calibrate, "validate": _show_validate, "screen_skipped": _show_skipped_screen,
             "tables": _show_tables}

    def show(stage: str, result) -> None:
        shows.get(stage, lambda st, path: click.echo(f"wrote {path}"))(st, result)

    on_event, close = _progress_printer()
    try:
        pipeline.all_stages(st, show, on_event)
    finally:
        close()


def _show_tables(st: study_mod.Study, res: dict) -> None:
    if res:
        click.echo("tabulated: " + ", ".join(f"{k} ({len(v)} rows)" for k, v in res.items()))


def _show_skipped_screen(st: study_mod.Study, exc: Exception) -> None:
    click.echo(f"error: {exc}", err=True)
    click.echo("(no plan takes its factors from the screening: `all` goes on without it)", err=True)


@main.command("scenes")
@click.option("--json", "as_json", is_flag=True)
@_reported
def scenes_cmd(as_json: bool) -> None:
    """List the scenes with their parameters, responses and fidelity levels."""
    decls = [load_scene(n) for n in available_scenes()]
    if as_json:
        click.echo(json.dumps({d.name: {"summary": d.summary,
                                        "parameters": {p.name: {"unit": p.unit, "default": p.default, "min": p.minimum,
                                                                "max": p.maximum, "role": p.role, "type": p.kind,
                                                                **({"choices": list(p.choices)} if p.choices else {})}
                                                       for p in d.parameters.values()},
                                        "responses": d.responses, "fidelity": d.fidelity} for d in decls}, indent=1))
        return
    for d in decls:
        click.echo(f"{d.name}: {d.summary}")
        click.echo("  parameters:")
        for p in d.parameters.values():
            allowed = {"file": f"file in {p.folder} or a path", "choice": " | ".join(p.choices)}.get(
                p.kind, f"[{p.minimum:g}, {p.maximum:g}]" if p.numeric else "")
            click.echo(f"    {p.name:28s} {p.unit:7s} default {p.default!s:<10} {allowed}  ({p.role})")
        click.echo("  responses:")
        for name, r in d.responses.items():
            click.echo(f"    {name:28s} {r['unit']:7s} {r.get('doc', '')}")
        click.echo("  fidelity: " + "; ".join(f"{k} ({v.get('doc', '')})" for k, v in d.fidelity.items()))


@main.command("try")
@click.argument("scene")
@click.option("--set", "sets", multiple=True, metavar="NAME=VALUE", help="A parameter in SI units (repeatable).")
@click.option("--fidelity", default="test", show_default=True)
@click.option("--seed", default=0, show_default=True)
@click.option("--workdir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where the scratch run directory goes (default: a new temporary folder).")
@click.option("--timeout", "timeout_s", default=3600.0, show_default=True, help="Seconds before the run is killed.")
@click.option("--json", "as_json", is_flag=True)
@click.option("--vtk", "vtk", is_flag=True, help="Write VTK frames for ParaView into <run directory>/vtk/.")
@click.option("--vtk-every", "vtk_every", default=2000, show_default=True, type=click.IntRange(1),
              help="Steps between two VTK frames (with --vtk; the last state is always written).")
@_reported
def try_cmd(scene: str, sets: tuple[str, ...], fidelity: str, seed: int, workdir: Path | None, timeout_s: float,
            as_json: bool, vtk: bool, vtk_every: int) -> None:
    """Run SCENE once in a scratch directory and print its responses."""
    out = trying.try_scene(scene, trying.parse_sets(list(sets)), fidelity=fidelity, seed=seed, workdir=workdir,
                           timeout_s=timeout_s, vtk_every_steps=vtk_every if vtk else 0)
    if as_json:
        click.echo(json.dumps(out, indent=1, default=str))
    else:
        click.echo(f"{scene} ({fidelity}): {out['status']}"
                   + (f" ({out['failure_class']}: {out['reason']})" if out["status"] != "ok" else ""))
        for k, v in out["responses"].items():
            click.echo(f"  {k:28s} {v:.6g}" if isinstance(v, (int, float)) else f"  {k:28s} {v}")
        click.echo(f"  wall time {out['wall_time_s']:.1f} s; run directory {out['run_dir']}")
        if vtk:
            click.echo(f"  VTK frames: {Path(out['run_dir']) / 'vtk' / 'frames.pvd'}")
    if out["status"] != "ok":
        sys.exit(EXIT_RUNS_FAILED)


@main.command("schema")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None)
def schema_cmd(output: Path | None) -> None:
    """Print (or write) the JSON schema of study files."""
    text = json.dumps(study_mod.STUDY_SCHEMA, indent=2) + "\n"
    if output:
        output.write_text(text)
    else:
        click.echo(text, nl=False)


@main.command("check")
@study_arg
@click.option("--plans", "build", is_flag=True,
              help="Build the designs too (their points against the scene's ranges) and count the jobs, as "
                   "`dem-cal plan` would, writing nothing (the design libraries cost about 1.5 s to load).")
@_reported
def check_cmd(study_file: Path, build: bool) -> None:
    """Check STUDY_FILE against the schema and the scene (values, units, ranges, lab files, plan options);
    write nothing."""
    st = study_mod.load_study(study_file)
    later = [p["name"] for p in st.plans if p.get("factors_from")]
    after = f"; planned after screening: {', '.join(later)}" if later else ""
    if not build:
        click.echo(f"{st.path}: valid ({len(st.plans)} plans{after}; `check --plans` builds their designs)")
        return
    planned = planning.expand(st)
    click.echo(f"{st.path}: valid ({len(planned)} plans, {sum(len(p.jobs) for p in planned)} jobs{after})")


if __name__ == "__main__":
    main()
