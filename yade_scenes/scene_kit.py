"""YADE-side plumbing shared by every scene.

A scene is a file ``yade_scenes/<scene>.py`` that reads as physics: it defines
``simulate(ctx)`` and ends with ``scene_kit.main(simulate)``.  Everything else a
run needs lives here, once: reading ``params.json`` from the run directory,
health checks (NaN, bodies leaving the domain, impossible speeds), a cache for
expensive packings, and the atomic ``result.json`` / ``series.csv`` writing of
the run-directory contract (docs/running.md).

This module runs inside YADE's Python (Debian's ``/usr/bin/python3`` with
YADE's module folder on ``sys.path``, or the ``yade`` launcher).  It imports
only the standard library, numpy and YADE; YADE only when a scene first asks
for ``O`` (``from scene_kit import O``) and numpy only in the helpers that use
it: a scene that simulates nothing (the tests' fault-injection scene) starts
in 0.04 s instead of the 0.17 s that importing numpy took.
"""
import glob
import hashlib
import json
import math
import numbers
import os
import sys
import time
import traceback


def _make_yade_importable():
    """Put YADE's module folder on sys.path when started by plain python3.

    Debian's ``python3-yade`` link points to a folder that does not exist; the
    modules live in ``/usr/lib/<triplet>/yade-double/py`` (docs/yade_notes.md).
    """
    if "yade" in sys.modules:
        return
    extra = os.environ.get("DEM_CAL_YADE_PY")
    candidates = [extra] if extra else []
    candidates += sorted(glob.glob("/usr/lib/*/yade*/py"))
    for folder in candidates:
        if folder and os.path.isdir(os.path.join(folder, "yade")):
            if folder not in sys.path:
                sys.path.insert(0, folder)
            return


_make_yade_importable()

import __main__  # noqa: E402

_omega = None


def omega():
    """YADE's ``Omega``, importing YADE on the first call.

    PyRunner commands (YADE's own helpers use them) run in ``__main__``'s
    namespace, which the yade launcher fills and plain python3 does not: it
    gets ``yade`` and ``O`` here.
    """
    global _omega
    if _omega is None:
        import yade
        from yade.wrapper import Omega

        _omega = Omega()
        __main__.yade = yade
        __main__.O = _omega
    return _omega


def __getattr__(name):
    """``scene_kit.O`` and ``from scene_kit import O``: YADE's Omega (imported then)."""
    if name == "O":
        return omega()
    raise AttributeError("module 'scene_kit' has no attribute %r" % name)


# Machine parts (liners, rolls, chutes, walls) share a mask bit the collider avoids between bodies of equal
# masks: parts never meet each other, rocks (mask 1) meet them.  Without it the collider lists, and
# InteractionLoop looks at every step, each pair of parts whose boxes meet (a side wall's box is a plane
# that every roll facet crosses).
MACHINE_MASK, MACHINE_PARTS_APART = 0b11, 0b10
RESULT_FILE = "result.json"
PARAMS_FILE = "params.json"
SERIES_FILE = "series.csv"
INVOCATIONS_FILE = "invocations.log"


class SceneFailure(Exception):
    """A run that ended without a usable result, with a failure class.

    Classes used by the scenes: ``exploded`` (NaN or infinite state, bodies
    leaving the domain, impossible speeds), ``no_breakage`` (the specimen
    never failed before the displacement limit), ``bad_params``.
    """

    def __init__(self, failure_class, reason, responses=None):
        super().__init__(reason)
        self.failure_class = failure_class
        self.reason = reason
        self.responses = responses or {}


class Context:
    """What a scene gets: its run directory, parameters, seed and fidelity."""

    def __init__(self, run_dir, params, seed, fidelity, threads):
        self.run_dir = run_dir
        self.params = params
        self.seed = seed
        self.fidelity = fidelity
        self.threads = threads
        self.timings = {}
        self.series = {}

    def timer(self, name):
        """Context manager adding the wall time of a block to ``timings[name]``."""
        ctx = self

        class _Timer:
            def __enter__(self):
                self.t0 = time.perf_counter()

            def __exit__(self, *exc):
                ctx.timings[name] = ctx.timings.get(name, 0.0) + time.perf_counter() - self.t0
                return False

        return _Timer()

    def add_series(self, name, columns, rows):
        """Keep a time series (columns with units in their names) for series.csv."""
        self.series[name] = (list(columns), rows)


def _run_dir_from_argv():
    """The run directory: first argument, or ``run_dir`` from a yade-batch table."""
    args = [a for a in sys.argv[1:] if not a.startswith("-")]
    if args:
        return os.path.abspath(args[0])
    from yade import utils  # yade-batch passes parameters through a table

    utils.readParamsFromTable(run_dir="", noTableOk=True, unknownOk=True)
    from yade.params import table

    if getattr(table, "run_dir", ""):
        return os.path.abspath(table.run_dir)
    raise SystemExit("usage: scene.py RUN_DIR (a folder holding params.json)")


def write_json_atomic(path, data):
    tmp = path + ".tmp.%d" % os.getpid()
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1, sort_keys=True, allow_nan=True)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _write_series(run_dir, series):
    """All series of a run in one long CSV: series,<columns...> (empty cells pad)."""
    if not series:
        return []
    columns = []
    for cols, _ in series.values():
        for c in cols:
            if c not in columns:
                columns.append(c)
    path = os.path.join(run_dir, SERIES_FILE)
    tmp = path + ".tmp.%d" % os.getpid()
    with open(tmp, "w") as f:
        f.write("series," + ",".join(columns) + "\n")
        for name, (cols, rows) in series.items():
            index = [columns.index(c) for c in cols]
            for row in rows:
                cells = [""] * len(columns)
                for i, v in zip(index, row):
                    cells[i] = repr(float(v))
                f.write(name + "," + ",".join(cells) + "\n")
    os.replace(tmp, path)
    return [SERIES_FILE]


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _clean(mapping):
    return {k: _finite_or_none(float(v)) if isinstance(v, numbers.Real) and not isinstance(v, bool) else v
            for k, v in mapping.items()}


def advance(steps):
    """Run ``steps`` time steps now (and write a VTK frame when one is due).

    ``O.run(n, True)`` costs about 40 ms per call in its wait loop (measured
    here), so a scene that samples every few dozen steps calls ``O.step()``.
    """
    O = omega()
    step = O.step
    for _ in range(steps):
        step()
    if _vtk is not None and O.iter >= _vtk.next_iter:
        _vtk.write()


def particle_state():
    """Per body id: (fragment, broken bonds) from the scene's bonds (``bonds.Bonder``), ({}, {}) without."""
    bonder = getattr(__main__, "dem_cal_bonder", None)
    return bonder.particle_state() if bonder is not None else ({}, {})


PARTICLE_COLUMNS = ["x_m", "y_m", "z_m", "radius_m", "fragment", "broken_bonds", "clump", "piece_size_m"]


def record_particles(ctx):
    """The final state of every sphere as the ``particles`` series: what the report draws of a run.

    ``piece_size_m`` is the volume-equivalent diameter of the piece the sphere belongs to: its fragment
    (the fragment's mass over the rock's density), its clump (the clump's mass over its spheres'
    density), or the sphere itself.
    """
    from yade.wrapper import Sphere

    O = omega()
    fragment, broken = particle_state()
    bonder = getattr(__main__, "dem_cal_bonder", None)
    spheres = [b for b in O.bodies if b is not None and isinstance(b.shape, Sphere)]
    fragment_mass = {}
    for b in spheres:
        if fragment.get(b.id, -1) >= 0:
            fragment_mass[fragment[b.id]] = fragment_mass.get(fragment[b.id], 0.0) + b.state.mass

    def piece_size(b):
        if fragment.get(b.id, -1) >= 0:
            return (6.0 * fragment_mass[fragment[b.id]] / (math.pi * bonder.props["density"])) ** (1.0 / 3.0)
        if b.clumpId >= 0 and b.clumpId != b.id:
            return (6.0 * O.bodies[b.clumpId].state.mass / (math.pi * b.material.density)) ** (1.0 / 3.0)
        return 2.0 * b.shape.radius

    rows = [(b.state.pos[0], b.state.pos[1], b.state.pos[2], b.shape.radius, fragment.get(b.id, -1),
             broken.get(b.id, 0), b.clumpId, piece_size(b)) for b in spheres]
    if rows:
        ctx.add_series("particles", PARTICLE_COLUMNS, rows)


class VtkFrames:
    """Frames of a run for ParaView, written through YADE's own ``yade.export.VTKExporter`` into ``vtk/``.

    Each frame: the spheres (radius, velocity, fragment: component of the intact-bond graph, -1 unbonded,
    broken_bonds, clump id), the facets of machines and walls, and the intact bonds as lines; ``frames.pvd``
    indexes them by frame (a frame's simulated time is in its files' comment line).  Frames come every
    ``every_steps`` steps (at the next ``advance`` after) and at the end of the run.
    """

    def __init__(self, run_dir, every_steps):
        from yade.export import VTKExporter

        self.folder = os.path.join(run_dir, "vtk")
        os.makedirs(self.folder, exist_ok=True)
        self.exporter = VTKExporter(os.path.join(self.folder, "run"))
        self.every = int(every_steps)
        self.next_iter = self.every
        self.frames = []  # (frame, {part: file name})

    def write(self):
        import yade.export
        from yade.wrapper import Facet, Sphere

        O = omega()
        fragment, broken = particle_state()
        yade.export.dem_cal_fields = {"fragment": fragment, "broken": broken}  # the exporter evaluates in its module
        n = len(self.frames)
        comment = "dem-cal frame %d, simulated time %.9g s, step %d" % (n, O.time, O.iter)
        parts = {}
        spheres = [b.id for b in O.bodies if b is not None and isinstance(b.shape, Sphere)]
        if spheres:
            self.exporter.exportSpheres(ids=spheres, numLabel=n, comment=comment, what={
                "velocity": "b.state.vel", "fragment": "dem_cal_fields['fragment'].get(b.id, -1)",
                "broken_bonds": "dem_cal_fields['broken'].get(b.id, 0)", "clump": "b.clumpId"})
            parts["spheres"] = "run-spheres-%08d.vtk" % n
        facets = [b.id for b in O.bodies if b is not None and isinstance(b.shape, Facet)]
        if facets:
            self.exporter.exportFacets(ids=facets, numLabel=n, comment=comment)
            parts["facets"] = "run-facets-%08d.vtk" % n
        bonder = getattr(__main__, "dem_cal_bonder", None)
        pairs = [(a, b) for a, b, *_, alive in bonder.bonds if alive and O.interactions.has(a, b)] if bonder else []
        if pairs:
            self.exporter.exportInteractions(ids=pairs, numLabel=n, comment=comment)
            parts["bonds"] = "run-intrs-%08d.vtk" % n
        self.frames.append((n, parts))
        self.next_iter = O.iter + self.every
        lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "<Collection>"]
        for frame, files in self.frames:
            lines += ['<DataSet timestep="%d" part="%d" name="%s" file="%s"/>' % (frame, k, part, name)
                      for k, (part, name) in enumerate(sorted(files.items()))]
        lines += ["</Collection>", "</VTKFile>"]
        with open(os.path.join(self.folder, "frames.pvd"), "w") as f:
            f.write("\n".join(lines) + "\n")


_vtk = None  # the run's VtkFrames when params.json asks for them


def check_health(domain_min, domain_max, max_speed_m_s, free_flight_ok=False):
    """Raise SceneFailure('exploded') on NaN state, escaped bodies or absurd speeds.

    YADE's release build has no NaN checks (docs/yade_notes.md): call this every few
    hundred steps.  Plain floats, not numpy: numpy's calls on one body's three numbers made the
    check cost 16-30 ms a call over a crusher's or an HPGR's bodies (cProfile).  With
    ``free_flight_ok`` a body that touches nothing may be fast or far (a sphere a brittle
    specimen threw off: with no contact it cannot gain energy); only its NaNs count.
    """
    O = omega()
    (x0, y0, z0), (x1, y1, z1) = (tuple(float(c) for c in domain_min), tuple(float(c) for c in domain_max))
    for b in O.bodies:
        if b is None:
            continue
        p = b.state.pos
        v = b.state.vel
        x, y, z, vx, vy, vz = p[0], p[1], p[2], v[0], v[1], v[2]
        if not all(map(math.isfinite, (x, y, z, vx, vy, vz))):
            raise SceneFailure("exploded", "body %d has a non-finite position or velocity at step %d" % (b.id, O.iter))
        inside = x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1
        speed = math.sqrt(vx ** 2 + vy ** 2 + vz ** 2)
        if (not inside or speed > max_speed_m_s) and free_flight_ok and not any(i.isReal for i in b.intrs()):
            continue
        if not inside:
            raise SceneFailure("exploded", "body %d left the domain box at step %d (pos %s)" % (b.id, O.iter, [x, y, z]))
        if speed > max_speed_m_s:
            raise SceneFailure("exploded", "body %d moves at %.3g m/s > %.3g m/s at step %d (t = %.4g s, at %s)"
                               % (b.id, speed, max_speed_m_s, O.iter, O.time, [round(c, 4) for c in (x, y, z)]))


def kinetic_energy(bodies):
    """Translational and rotational kinetic energy (J) of ``bodies`` (plain floats, as in check_health).

    A clump's inertia is principal in its own frame: its angular velocity is turned into that frame.
    """
    total = 0.0
    for b in bodies:
        s = b.state
        w, inertia = (s.ori.conjugate() * s.angVel if b.isClump else s.angVel), s.inertia
        total += 0.5 * (s.mass * s.vel.squaredNorm() + inertia[0] * w[0] ** 2 + inertia[1] * w[1] ** 2
                        + inertia[2] * w[2] ** 2)
    return total


class EnergyBalance:
    """The work a loading platen does on a rock or specimen, and the health check that holds its spheres to it.

    ``add(displacement_m, force_N)`` after each sample (trapezoids); ``check()`` raises ``exploded`` when
    ``bodies`` hold more kinetic energy than that work, and on NaNs, escapes and speeds past
    ``wave_speed_m_s``, a sphere in free flight allowed (check_health).  The energy balance, not a speed
    limit, tells an instability from a brittle rock's release: a sphere thrown off at failure moves at up
    to ~sigma/sqrt(rho E) of the stress it carried (tens of m/s at a few hundred MPa), while a time step
    too large makes energy out of nothing.
    """

    def __init__(self, bodies, box_lo, box_hi, wave_speed_m_s, by):
        self.bodies, self.box, self.wave_speed, self.by = bodies, (box_lo, box_hi), wave_speed_m_s, by
        self.work_J, self._last = 0.0, (0.0, 0.0)

    def add(self, displacement_m, force_N):
        d0, f0 = self._last
        self.work_J += 0.5 * (force_N + f0) * (displacement_m - d0)
        self._last = (displacement_m, force_N)

    def check(self):
        kinetic = kinetic_energy(self.bodies)
        if not kinetic <= max(self.work_J, 0.0) + 1e-12:
            raise SceneFailure("exploded", "the spheres' kinetic energy %.4g J exceeds the %.4g J %s did on them at "
                               "step %d (energy made by the integration: lower timestep_safety)"
                               % (kinetic, self.work_J, self.by, omega().iter))
        check_health(self.box[0], self.box[1], self.wave_speed, free_flight_ok=True)


def machine_material(young_Pa, poisson_ratio, friction_coefficient):
    """A machine part's material (liners, rolls, walls, platens): steel's density with the rock's elastic
    constants, so that a contact with it is as stiff as one between rocks (no smaller time step), and its own
    friction coefficient (YADE takes the angle)."""
    from yade.wrapper import FrictMat

    return FrictMat(young=young_Pa, poisson=poisson_ratio, density=7800.0, frictionAngle=math.atan(friction_coefficient))


def _short_window(p):
    return SceneFailure("bad_params", "max_time_s %.3g leaves fewer than three samples after steady_start_s %.3g"
                        % (p["max_time_s"], p["steady_start_s"]))


def check_steady_window(p):
    """bad_params before the first step when ``max_time_s`` leaves fewer than three samples (of
    ``sample_interval_s``) after ``steady_start_s``, rather than after the whole run, as steady_samples would."""
    if p["max_time_s"] - p["steady_start_s"] < 3 * p["sample_interval_s"]:
        raise _short_window(p)


def steady_samples(t, start_s, p):
    """The samples from ``start_s`` on (a steady window); bad_params when fewer than three are left."""
    steady = t >= start_s - 1e-12
    if steady.sum() < 3:
        raise _short_window(p)
    return steady


def batch_standard_error(samples, batches=5, times=None):
    """Standard error of the mean of correlated samples (a steady window's): the scatter of the means of
    ``batches`` contiguous batches over sqrt(batches); with ``times``, of the slope of the samples against
    them (a rate: a cumulated mass).  nan with fewer than two batches or two samples a batch.

    Samples a few steps apart are nearly equal (roll torques: lag-1 correlation ~1), so the plain
    sd/sqrt(n) would claim far more certainty than the window holds.
    """
    import numpy as np

    x = np.asarray(samples, float)
    if batches < 2 or len(x) < 2 * batches:
        return float("nan")
    chunks = np.array_split(np.arange(len(x)), batches)
    if times is None:
        values = [x[c].mean() for c in chunks]
    else:
        t = np.asarray(times, float)
        values = [np.polyfit(t[c], x[c], 1)[0] for c in chunks]
    return float(np.std(values, ddof=1) / math.sqrt(batches))


def cached_pack(key, build):
    """Load a SpherePack cached under a hash of ``key``, or build and cache it.

    The cache folder is ``$DEM_CAL_CACHE_DIR`` (dem-cal points it into the study
    directory) or ``~/.cache/dem-cal``.  Returns ``(pack, was_cached)``.  A new
    pack is always read back from its file, so that a run gives the same result
    whether the packing was cached or not (the file rounds the coordinates).
    """
    from yade import pack

    folder = os.environ.get("DEM_CAL_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "dem-cal")
    folder = os.path.join(folder, "packings")
    os.makedirs(folder, exist_ok=True)
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    path = os.path.join(folder, digest + ".spheres")
    cached = os.path.exists(path)
    if not cached:
        tmp = path + ".tmp.%d" % os.getpid()
        build().save(tmp)
        os.replace(tmp, path)
        with open(os.path.join(folder, digest + ".json"), "w") as f:
            json.dump(key, f, sort_keys=True)
    sp = pack.SpherePack()
    sp.load(path)
    return sp, cached


def main(simulate):
    """Run ``simulate(ctx)`` in the run directory and write result.json.

    ``simulate`` returns ``{"responses": {...}, "diagnostics": {...}}`` or raises
    SceneFailure.  Exit code 0 means result.json was written (status ok or a
    classified failure); an unexpected exception writes a ``scene_error``
    result with the traceback and exits 1.
    """
    run_dir = _run_dir_from_argv()
    with open(os.path.join(run_dir, PARAMS_FILE)) as f:
        spec = json.load(f)
    threads = int(os.environ.get("OMP_NUM_THREADS", "1"))
    with open(os.path.join(run_dir, INVOCATIONS_FILE), "a") as f:
        f.write("%d %.3f\n" % (os.getpid(), time.time()))
    ctx = Context(run_dir, spec["params"], int(spec.get("seed", 0)), spec.get("fidelity", "default"), threads)
    global _vtk
    every = int((spec.get("output") or {}).get("vtk_every_steps") or 0)
    _vtk = VtkFrames(run_dir, every) if every > 0 else None
    t0 = time.perf_counter()
    status, failure_class, reason, responses, diagnostics, code = "ok", None, None, {}, {}, 0
    try:
        out = simulate(ctx)
        responses = out.get("responses", {})
        diagnostics = out.get("diagnostics", {})
        if _omega is not None:
            record_particles(ctx)
        if _vtk is not None:
            _vtk.write()
    except SceneFailure as e:
        status, failure_class, reason, responses = "failed", e.failure_class, e.reason, e.responses
    except Exception:  # noqa: BLE001 - any scene bug becomes a recorded failure
        status, failure_class, reason, code = "failed", "scene_error", traceback.format_exc(), 1
        sys.stderr.write(reason)
    t_io = time.perf_counter()
    files = _write_series(run_dir, ctx.series)
    ctx.timings["io_s"] = time.perf_counter() - t_io
    if _omega is not None:  # a scene that never asked for YADE has no steps to report
        import yade.config

        diagnostics.update({"steps": int(_omega.iter), "dt_s": float(_omega.dt),
                            "simulated_time_s": float(_omega.time), "yade_version": str(yade.config.version)})
    diagnostics.update({
        "wall_time_s": time.perf_counter() - t0,
        "timings_s": ctx.timings,
        "threads": threads,
        "pid": os.getpid(),
    })
    write_json_atomic(os.path.join(run_dir, RESULT_FILE), {
        "status": status,
        "failure_class": failure_class,
        "reason": reason,
        "responses": _clean(responses),
        "diagnostics": diagnostics,
        "series_files": files,
    })
    sys.stdout.flush()
    os._exit(code)  # skip YADE's slow interpreter teardown
