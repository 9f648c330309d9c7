"""The machines on a calibrated rock: a cone crusher or HPGR study naming a single-particle material card
runs with the card's rock (its values in every run, its particle size checked), its run ids follow the
card, and a short real run of each machine on the card finishes with the card's values in its params."""
import json
from pathlib import Path

import pytest

from conftest import requires_yade, scene_card, write_study
from dem_cal import load_study, results_frame, run
from dem_cal.errors import StudyError
from dem_cal.planning import expand

ROCK = {"young_modulus_Pa": 4.0e10, "bond_tensile_strength_Pa": 3.8e7, "bond_model": "moment",
        "density_kg_m3": 2750.0}
MACHINES = {  # a short window of each machine's test level and one factor at two levels
    "cone_crusher": ({"max_time_s": 0.15, "steady_start_s": 0.1},
                     {"name": "eccentric_frequency_Hz", "low": 12.0, "high": 16.0, "unit": "Hz"}),
    "hpgr": ({"max_time_s": 0.1, "steady_start_s": 0.06},
             {"name": "spring_stiffness_N_m", "low": 2.0e6, "high": 2.0e7, "unit": "N/m", "log": True}),
}


def card_file(folder: Path, sphere_radius_m: float = 0.003, **rock) -> Path:
    """The card of a single-particle calibration at ``sphere_radius_m`` whose pick is ``ROCK`` (with ``rock``
    changed)."""
    return scene_card(folder, "single_particle", {**ROCK, **rock, "sphere_radius_m": sphere_radius_m},
                      parameters={**ROCK, **rock})


def machine_study(folder: Path, scene: str, card: Path, resolution: str | None = "card", **fixed) -> Path:
    window, factor = MACHINES[scene]
    return write_study(folder, {
        "name": f"{scene}_on_a_card", "scene": scene, "fidelity": "test",
        "material": card.name if resolution is None else {"card": card.name, "resolution": resolution},
        "fixed": {**window, **fixed}, "factors": [factor],
        "responses": ["mass_flow_kg_s", "mass_balance_error"],
        "plans": [{"name": "two", "design": "full_factorial", "levels": 2}], "seed": 1,
        "executor": {"jobs": 2, "threads_per_job": 1, "timeout_s": 900, "retries": 0}}, f"{scene}.yaml")


def planned(path: Path) -> list[dict]:
    return [r for plan in expand(load_study(path)) for r in plan.runs]


@pytest.mark.parametrize("scene", sorted(MACHINES))
def test_a_machine_study_takes_the_cards_rock_and_its_run_ids_follow_the_card(tmp_path, scene):
    card = card_file(tmp_path)
    runs = planned(machine_study(tmp_path, scene, card))
    assert len(runs) == 2
    for r in runs:
        assert {k: r["params"][k] for k in ROCK} == ROCK
        assert r["params"]["sphere_radius_m"] == 0.003  # the card's resolution, `resolution: card`
    softer = planned(machine_study(tmp_path, scene, card_file(tmp_path, young_modulus_Pa=2.0e10)))
    assert {r["params"]["young_modulus_Pa"] for r in softer} == {2.0e10}
    assert not {r["run_id"] for r in runs} & {r["run_id"] for r in softer}  # another rock, other runs
    # the study's own values win over the card's
    mine = planned(machine_study(tmp_path, scene, card, young_modulus_Pa=3.0e10))
    assert {r["params"]["young_modulus_Pa"] for r in mine} == {3.0e10}


def test_a_card_made_at_another_particle_size_is_refused_unless_the_study_says_what_to_do(tmp_path):
    fine = card_file(tmp_path, sphere_radius_m=0.001)
    with pytest.raises(StudyError, match=r"sphere_radius_m = 0.001 m .*runs it at 0.003 m .*resolution: card"):
        load_study(machine_study(tmp_path, "cone_crusher", fine, resolution=None))
    unscaled = planned(machine_study(tmp_path, "cone_crusher", fine, resolution="unscaled"))
    assert {r["params"]["sphere_radius_m"] for r in unscaled} == {0.003}
    assert {r["params"]["young_modulus_Pa"] for r in unscaled} == {ROCK["young_modulus_Pa"]}


@requires_yade
@pytest.mark.slow
@pytest.mark.parametrize("scene", sorted(MACHINES))
def test_a_short_real_run_of_each_machine_on_a_card(tmp_path, scene):
    """Each run of the study finishes in YADE with the card's rock in its params and closes its mass balance."""
    study = load_study(machine_study(tmp_path, scene, card_file(tmp_path)))
    run(study)
    frame = results_frame(study)
    assert (frame.status == "ok").all() and len(frame) == 2, frame.get("reason")
    assert (frame.mass_balance_error.abs() < 0.01).all()
    for rid in frame.run_id:
        params = json.loads((study.study_dir / "runs" / rid / "params.json").read_text())["params"]
        assert {k: params[k] for k in ROCK} == ROCK and params["sphere_radius_m"] == 0.003
