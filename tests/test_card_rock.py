"""A material card's rock in a YADE script of one's own (examples/yade_with_card.py, the docs' script):
`yade_scenes/card_rock.py` builds the card's bond model, contact and resolution, in real YADE."""
import os
import re
import subprocess
from pathlib import Path

import pytest

from conftest import ROOT, SCENES, requires_yade, scene_card

pytestmark = requires_yade


def card_file(folder: Path, **values) -> Path:
    """A card of the Brazilian scene's rock at its test level, with ``values`` changed."""
    return scene_card(folder, "brazilian", values)


def script(card: Path) -> tuple[int, int, float, int]:
    out = subprocess.run(["/usr/bin/python3", str(ROOT / "examples" / "yade_with_card.py"), str(card)],
                         env={**os.environ, "PYTHONPATH": str(SCENES), "OMP_NUM_THREADS": "1"},
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    spheres, bonds = map(int, re.search(r"(\d+) spheres, (\d+) \w+ bonds", out.stdout).groups())
    stress, broken = re.search(r"stress ([\d.e+-]+) MPa, bonds broken (\d+)", out.stdout).groups()
    return spheres, bonds, float(stress), int(broken)


@pytest.mark.parametrize("model", ["moment", "jcfpm"])
def test_the_docs_script_builds_the_cards_rock_and_it_carries_load(tmp_path, model):
    """The rock is packed at the card's particle size and bonded with its model; a stiffer card's rock
    carries more stress at the same strain (same packing: same seed and radius)."""
    soft = script(card_file(tmp_path, bond_model=model, young_modulus_Pa=1.5e10))
    stiff = script(card_file(tmp_path, bond_model=model, young_modulus_Pa=4.5e10))
    spheres, bonds, stress, _ = soft
    assert spheres > 30 and bonds > spheres  # a bonded packing, more than one bond a sphere
    assert (stiff[0], stiff[1]) == (spheres, bonds)
    assert 0 < stress < stiff[2]


def test_the_docs_show_the_script_the_test_runs():
    doc = (ROOT / "docs" / "material_cards.md").read_text()
    shown = re.search(r"```python\n(.*?)```", doc, re.S).group(1)
    code = (ROOT / "examples" / "yade_with_card.py").read_text().split('"""\n', 1)[1].lstrip("\n")
    assert shown == code
