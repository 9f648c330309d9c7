"""A calibrated rock from a dem-cal material card, for a YADE script of one's own.

``CardRock(path)`` reads the card (YAML, ``dem-cal export STUDY --material PICK``) and builds what a
bonded-particle rock needs in YADE, exactly as the card's scene built it: the contact material the
spheres meet on once a bond breaks (Hertz-Mindlin with the card's restitution), the bond model of the
card (``bonds.Bonder``: JCFpm or the moment bond) with its interaction functors, and the particle size
the rock was calibrated at (``radius_m``, ``sphere_radius_spread``).  A rock is that resolution's rock: pack
it at ``radius_m``.  docs/material_cards.md has a 20-line script that uses it.

Runs inside YADE's Python, like the scenes (``import scene_kit`` first puts YADE on ``sys.path``).
"""
import json
import math
import os

import yaml

from scene_kit import O  # first: it puts YADE on sys.path

import bonds

NEEDED = ("bond_model", "young_modulus_Pa", "stiffness_ratio", "friction_coefficient", "density_kg_m3",
          "poisson_ratio", "restitution", "bond_tensile_strength_Pa", "interaction_range", "bond_radius_ratio",
          "sphere_radius_spread", "sphere_radius_m")


def current_names(scene, values):
    """A card's values under the scene's current names: an old card (its names declared as aliases in the
    scene's JSON) still builds its rock, a friction angle becoming its coefficient."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "%s.json" % scene)
    aliases = json.load(open(path)).get("aliases", {}) if os.path.exists(path) else {}
    out = {}
    for name, value in values.items():
        alias = aliases.get(name)
        alias = {"name": alias} if isinstance(alias, str) else alias
        if alias:
            name, value = alias["name"], math.tan(value) if alias.get("convert") == "tan" else value
        out[name] = value
    return out


class CardRock:
    """The rock of a material card: ``bonder``, ``ig2s``, ``ip2s``, ``laws`` for the interaction loop,
    ``radius_m`` and ``sphere_radius_spread`` for the packing, ``contact`` (the id of the spheres' material once
    bonded, for walls too), ``values`` (SI) for the rest."""

    def __init__(self, path, scene=None):
        with open(path) as f:
            card = yaml.safe_load(f)
        if not isinstance(card, dict) or card.get("format") != "dem-cal material card":
            raise ValueError("%s is not a dem-cal material card" % path)
        records = card["scenes"]
        scene = scene or next((s for s, r in records.items() if "bond_model" in r), None)
        if scene not in records or "bond_model" not in records[scene]:
            raise ValueError("%s holds no bonded rock%s; its scenes: %s"
                             % (path, " for scene %r" % scene if scene else "", sorted(records)))
        v = self.values = current_names(scene, {name: entry["value"] for name, entry in records[scene].items()})
        missing = [n for n in NEEDED if n not in v]
        if missing:
            raise ValueError("%s: scene %r lacks %s" % (path, scene, missing))
        self.scene, self.congruent = scene, card["verification"]["congruent"]
        self.radius_m = v["sphere_radius_m"]
        self.sphere_radius_spread = v["sphere_radius_spread"]
        tensile = v["bond_tensile_strength_Pa"]
        shear = v["bond_shear_strength_Pa"] if "bond_shear_strength_Pa" in v else v["bond_shear_ratio"] * tensile
        from yade.wrapper import FrictMat

        self.contact = contact = O.materials.append(FrictMat(young=v["young_modulus_Pa"], poisson=v["poisson_ratio"],
                                              frictionAngle=math.atan(v["friction_coefficient"]), density=v["density_kg_m3"]))
        self.bonder = bonds.Bonder(v["bond_model"], contact, v["young_modulus_Pa"], v["stiffness_ratio"],
                                   math.atan(v["friction_coefficient"]), v["density_kg_m3"], tensile, shear,
                                   v["interaction_range"], v["bond_radius_ratio"])
        hertz, hertz_law = bonds.hertz_mindlin(v["restitution"])
        self.ig2s = [self.bonder.ig2]
        self.ip2s = self.bonder.ip2s + [hertz]
        self.laws = self.bonder.laws + [hertz_law]

    def bond(self, ids, seed=0):
        """Bond the spheres ``ids`` (made with ``bonding_material()``) into one rock; returns the bonds made."""
        import numpy as np

        return self.bonder.bond([list(ids)], self.values.get("bond_strength_distribution", "equal"),
                                self.values.get("bond_strength_cv", 0.0), np.random.default_rng(seed))

    def bonding_material(self):
        """The material to give the spheres of one new rock (a fresh one per rock)."""
        return self.bonder.bonding_material()
