"""Layers point one way: doe/ knows nothing of dem_cal; scenes import only YADE, numpy, stdlib and their helpers."""
import ast
import json
import subprocess
import sys
from pathlib import Path

from conftest import ROOT


def imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_numerical_packages_do_not_import_dem_cal():
    for package in ("doe", "surrogates", "optim"):
        for path in (ROOT / package).rglob("*.py"):
            assert "dem_cal" not in imports(path), path


def test_scenes_import_only_yade_numpy_scipy_yaml_stdlib_and_their_helpers():
    helpers = {p.stem for p in (ROOT / "yade_scenes").glob("*.py")}  # scene_kit, clump_templates, ...
    # scipy and yaml are Debian's python3-scipy and python3-yaml, in YADE's interpreter (setup.sh installs
    # them if missing); yaml only for reading material cards (card_rock)
    allowed = {"yade", "numpy", "scipy", "yaml", "__main__"} | helpers | set(sys.stdlib_module_names)
    for path in (ROOT / "yade_scenes").glob("*.py"):
        extra = imports(path) - allowed
        assert not extra, (path.name, extra)


def test_the_cli_loads_no_heavy_library_before_a_command_needs_it():
    """`import dem_cal.cli` (what --help, check, status, scenes and schema pay first) loads none of
    matplotlib, scikit-learn, pymoo, pydoe or pandas; every stage the package exports resolves."""
    probe = ("import sys, dem_cal, dem_cal.cli; heavy = ('matplotlib', 'sklearn', 'pymoo', 'pydoe', 'pandas'); "
             "print(sorted({m.split('.')[0] for m in sys.modules} & set(heavy)))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    import dem_cal

    assert all(callable(getattr(dem_cal, n)) for n in dem_cal.__all__ if n != "STUDY_SCHEMA")


def test_check_answers_without_the_design_libraries_and_check_plans_builds_the_designs():
    """`dem-cal check` validates a study, lab files included, without loading pydoe, scikit-learn, pymoo,
    matplotlib or pandas (the part that costs seconds); `check --plans` builds the designs and counts the
    jobs."""
    study = ROOT / "examples" / "brazilian_granite.yaml"
    probe = ("import sys\nfrom dem_cal.cli import main\nfor args in (['check', sys.argv[1]], ['check', '--plans', "
             "sys.argv[1]]):\n    try:\n        main(args)\n    except SystemExit as exc:\n        assert not exc.code\n"
             "    print(sorted({m.split('.')[0] for m in sys.modules} & {'pydoe', 'sklearn', 'pymoo', 'matplotlib', "
             "'pandas'}))")
    out = subprocess.run([sys.executable, "-c", probe, str(study)], capture_output=True, text=True)
    lines = out.stdout.splitlines()
    assert out.returncode == 0, out.stderr
    assert "valid (2 plans; planned after screening: rsm" in lines[0] and lines[1] == "[]"
    assert "valid (1 plans, 9 jobs; planned after screening: rsm)" in lines[2] and lines[3] == "['pydoe']"


def test_status_of_a_planned_study_answers_without_pandas(tmp_path, fault_scenes):
    """`dem-cal status` reads the store and prints the jobs without loading pandas or the design libraries;
    its JSON holds one record per job."""
    from conftest import write_study
    from dem_cal import load_study, plan

    data = {"name": "quick", "scene": "faulty", "fidelity": "test",
            "factors": [{"name": "x", "low": -1.0, "high": 1.0, "unit": "m"}],
            "plans": [{"name": "p", "design": "full_factorial", "levels": 3}]}
    path = write_study(tmp_path, data)
    plan(load_study(path))
    probe = ("import sys, json\nfrom dem_cal.cli import main\nfor args in (['status', sys.argv[1]], "
             "['status', '--json', sys.argv[1]]):\n    try:\n        main(args)\n    except SystemExit as exc:\n"
             "        assert not exc.code\n"
             "print(sorted({m.split('.')[0] for m in sys.modules} & {'pandas', 'pydoe', 'sklearn', 'pymoo'}))")
    out = subprocess.run([sys.executable, "-c", probe, str(path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("pending: 3") and lines[-1] == "[]"
    table = lines[1:5]
    assert table[0].split()[:4] == ["plan", "point", "condition", "replicate"] and len(lines[1:5]) == 4
    runs = json.loads("\n".join(lines[5:-1]))["runs"]
    assert [r["status"] for r in runs] == ["pending"] * 3 and sorted(r["x"] for r in runs) == [-1.0, 0.0, 1.0]


def test_a_wheel_ships_every_scene_file_and_the_schema():
    """`yade_scenes` and `dem_cal` are packages of the wheel: every file of them in the checkout is one of their
    modules or matches their package data (a scene, a helper, a declaration, a shape, a chamber profile; the
    study schema, the report template)."""
    import fnmatch
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for top in ("dem_cal", "yade_scenes"):
        files = [p.relative_to(ROOT) for p in (ROOT / top).rglob("*") if p.is_file() and "__pycache__" not in p.parts]
        unshipped = [f.as_posix() for f in files
                     if ".".join(f.parent.parts) not in config["packages"]  # every folder is a listed package
                     or not any(fnmatch.fnmatch(f.name, pat)
                                for pat in config["package-data"].get(".".join(f.parent.parts), []) + ["*.py"])]
        assert files and not unshipped, unshipped
