"""Design plans in coded units, built on ``pydoe`` and ``scipy.stats.qmc``.

Every function takes the factor names first and returns a :class:`Design`:
the coded matrix (one row a run, one column a factor; two-level designs at
+-1), the kind of every point (``factorial``, ``axial``, ``center``,
``sample``, ``foldover``) and what a user needs to judge the plan (resolution
and aliases, alpha, discrepancy).  Each docstring says how many runs it costs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations
from typing import Sequence

import numpy as np


def _pydoe():
    """pydoe, imported on first use: its package import loads its sensitivity analysis and scipy.stats (about
    a second), which ``dem-cal --help`` and ``check`` do not need."""
    import pydoe

    return pydoe


def _qmc():
    from scipy.stats import qmc

    return qmc


@dataclass
class Design:
    """A plan in coded units: ``coded[i, j]`` is factor ``factors[j]`` in run ``i``."""

    family: str
    factors: list[str]
    coded: np.ndarray
    point_kind: list[str]
    info: dict = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        return int(self.coded.shape[0])

    def two_level_part(self) -> np.ndarray:
        """The factorial (+-1) points, the part an augmentation builds on."""
        mask = np.array([k in ("factorial", "foldover") for k in self.point_kind])
        return self.coded[mask]


def _check_factors(factors: Sequence[str], minimum: int, family: str) -> list[str]:
    names = list(factors)
    if len(names) < minimum:
        raise ValueError(f"A {family} design needs at least {minimum} factors. Got {len(names)}.")
    if len(set(names)) != len(names):
        raise ValueError(f"Factor names must be unique. Got {names}.")
    return names


def _letters(n: int) -> list[str]:
    return [chr(ord("A") + i) if i < 26 else f"X{i}" for i in range(n)]


def defining_words(coded: np.ndarray, max_order: int | None = None) -> list[tuple[int, ...]]:
    """Words of the defining relation: factor subsets whose product column is constant.

    A two-level fractional factorial I = ABD = ... has exactly these words; the
    resolution is the length of the shortest one.
    """
    k = coded.shape[1]
    max_order = max_order or k
    words = []
    for order in range(2, max_order + 1):
        for subset in combinations(range(k), order):
            product = np.prod(coded[:, subset], axis=1)
            if np.all(product == product[0]):
                words.append(subset)
    return words


def alias_structure(coded: np.ndarray, factors: Sequence[str], max_order: int = 2) -> dict[str, list[str]]:
    """Each main effect and two-factor interaction with the effects it is fully aliased with."""
    k = len(factors)
    effects = [(i,) for i in range(k)] + list(combinations(range(k), 2))[: 200 if max_order >= 2 else 0]
    columns = {e: np.prod(coded[:, e], axis=1) for e in effects}
    names = {e: "*".join(factors[i] for i in e) for e in effects}
    aliases = {}
    for e in effects:
        same = [names[o] for o in effects if o != e and abs(columns[e] @ columns[o]) == len(coded)]
        aliases[names[e]] = same
    return aliases


def _resolution(words: list[tuple[int, ...]]) -> int | None:
    return min(len(w) for w in words) if words else None


def plackett_burman(factors: Sequence[str]) -> Design:
    """Plackett & Burman (1946) screening design.

    Costs the smallest multiple of 4 runs above the number of factors
    (k=9 -> 12 runs).  Resolution III: main effects are orthogonal to each
    other but partially aliased with two-factor interactions.
    """
    names = _check_factors(factors, 2, "Plackett-Burman")
    coded = _pydoe().pbdesign(len(names)).astype(float)
    return Design("plackett_burman", names, coded, ["factorial"] * len(coded),
                  {"resolution": 3, "aliasing": "main effects partially aliased with two-factor interactions"})


def fractional_factorial(factors: Sequence[str], resolution: int | None = None,
                         generators: str | None = None) -> Design:
    """Two-level fractional factorial 2^(k-p), by resolution or by generators.

    Costs 2^(k-p) runs: the smallest fraction of the asked resolution
    (pydoe's ``fracfact_by_res``), or the one the generator string defines
    (``"a b c ab ac"``: columns four and five aliased with AB and AC).
    """
    names = _check_factors(factors, 2, "fractional factorial")
    if generators:
        coded = _pydoe().fracfact(generators).astype(float)
        if coded.shape[1] != len(names):
            raise ValueError(f"The generators {generators!r} define {coded.shape[1]} columns "
                             f"but there are {len(names)} factors.")
    else:
        coded = _pydoe().fracfact_by_res(len(names), resolution or 4).astype(float)
    words = defining_words(coded)
    letters = _letters(len(names))
    info = {
        "resolution": _resolution(words),
        "defining_relation": ["".join(letters[i] for i in w) for w in words],
        "letters": dict(zip(letters, names)),
        "aliases": {k: v for k, v in alias_structure(coded, names).items() if v},
    }
    return Design("fractional_factorial", names, coded, ["factorial"] * len(coded), info)


def full_factorial(factors: Sequence[str], levels: int | Sequence[int] = 2) -> Design:
    """Full factorial: every combination of the levels (prod(levels) runs; 2^k for two levels)."""
    names = _check_factors(factors, 1, "full factorial")
    lv = [levels] * len(names) if isinstance(levels, int) else list(levels)
    if len(lv) != len(names) or any(n < 2 for n in lv):
        raise ValueError(f"levels must be one int >= 2 or one per factor. Got {levels!r}.")
    raw = _pydoe().fullfact(lv)
    coded = np.column_stack([2.0 * raw[:, j] / (lv[j] - 1) - 1.0 for j in range(len(names))])
    return Design("full_factorial", names, coded, ["factorial"] * len(coded), {"levels": lv})


def rotatable_alpha(n_factorial_points: int) -> float:
    """Box & Hunter (1957): alpha = n_F^(1/4) makes the prediction variance rotatable."""
    return float(n_factorial_points) ** 0.25


def _axial_and_center(k: int, alpha: float, center: int) -> tuple[np.ndarray, list[str]]:
    star, _ = _pydoe().star(k, alpha="faced")
    axial = star * alpha
    centers = _pydoe().repeat_center(k, center) if center > 0 else np.zeros((0, k))
    return np.vstack([axial, centers]), ["axial"] * len(axial) + ["center"] * len(centers)


def _alpha_value(alpha: str | float, n_factorial: int, k: int) -> float:
    if isinstance(alpha, str):
        if alpha == "rotatable":
            return rotatable_alpha(n_factorial)
        if alpha == "orthogonal":
            _, value = _pydoe().star(k, alpha="orthogonal", n_cube=n_factorial)
            return float(value)
        if alpha == "faced":
            return 1.0
        raise ValueError(f"alpha must be 'rotatable', 'orthogonal', 'faced' or a number > 0. Got {alpha!r}.")
    if not float(alpha) > 0:
        raise ValueError(f"alpha must be > 0. Got {alpha!r}.")
    return float(alpha)


def central_composite(factors: Sequence[str], face: str = "circumscribed", alpha: str | float = "rotatable",
                      center: int = 4) -> Design:
    """Central composite design (Box & Wilson 1951).

    Costs 2^k factorial + 2k axial + ``center`` runs (k=3, 4 centres: 18).
    ``face``: ``circumscribed`` (axial points at +-alpha, outside the cube),
    ``inscribed`` (the same design shrunk so the axial points sit at +-1) or
    ``faced`` (alpha = 1).
    """
    names = _check_factors(factors, 2, "central composite")
    k = len(names)
    cube = _pydoe().ff2n(k).astype(float)
    design = augment_to_ccd(Design("full_factorial", names, cube, ["factorial"] * len(cube)),
                            alpha=1.0 if face == "faced" else alpha, center=center)
    if face == "inscribed":
        design.coded = design.coded / design.info["alpha"]
    elif face not in ("circumscribed", "faced"):
        raise ValueError(f"face must be 'circumscribed', 'inscribed' or 'faced'. Got {face!r}.")
    design.family = "central_composite"
    design.info["face"] = face
    return design


def augment_to_ccd(base: Design, alpha: str | float = "rotatable", center: int = 4) -> Design:
    """Sequential augmentation: a two-level design plus axial and centre points.

    Costs 2k axial + ``center`` new runs on top of the base; the base runs are
    kept as they are (so their simulations are reused).  A rotatable alpha uses
    the number of factorial points of the base, n_F^(1/4).
    """
    cube = base.two_level_part()
    if len(cube) == 0 or not np.all(np.isin(cube, (-1.0, 1.0))):
        raise ValueError(f"augment_to_ccd needs a two-level base design; {base.family!r} has no +-1 part.")
    k = cube.shape[1]
    value = _alpha_value(alpha, len(cube), k)
    extra, kinds = _axial_and_center(k, value, center)
    info = dict(base.info)
    info.update({"alpha": value, "alpha_rule": alpha if isinstance(alpha, str) else "chosen",
                 "center_points": center, "base_family": base.family, "base_runs": base.n_runs})
    return Design("central_composite", list(base.factors), np.vstack([base.coded, extra]),
                  list(base.point_kind) + kinds, info)


def definitive_screening(factors: Sequence[str]) -> Design:
    """Definitive screening design (Jones & Nachtsheim 2011) at three levels, from pydoe's conference matrices.

    Costs 2k + 1 runs for even k and 2k + 3 for odd k (a fake factor's pair; k=5 -> 13): a fold-over
    pair per factor with that factor at 0, and a centre run.  Main effects are orthogonal to each other and to
    every two-factor interaction and quadratic effect, and the three levels let a screen see curvature.
    """
    names = _check_factors(factors, 3, "Definitive screening")
    coded = _pydoe().definitive_screening_design(len(names)).astype(float)
    kinds = ["center" if not row.any() else "screening" for row in coded]
    return Design("definitive_screening", names, coded, kinds,
                  {"aliasing": "main effects orthogonal to each other, to two-factor interactions and to "
                               "quadratic effects", "center_points": kinds.count("center")})


def box_behnken(factors: Sequence[str], center: int | None = None) -> Design:
    """Box & Behnken (1960): three levels, no corner points.

    Costs 2k(k-1) edge-midpoint runs plus centres (k=3: 12 + 3).
    """
    names = _check_factors(factors, 3, "Box-Behnken")
    coded = _pydoe().bbdesign(len(names), center=center).astype(float)
    kinds = ["center" if np.all(row == 0) else "factorial" for row in coded]
    return Design("box_behnken", names, coded, kinds, {"center_points": kinds.count("center")})


def latin_hypercube(factors: Sequence[str], n: int, seed: int = 0, optimization: str | None = "random-cd") -> Design:
    """Latin hypercube of ``n`` runs (McKay et al. 1979), seeded.

    Exactly one point in each of the n strata of every factor; ``optimization``
    ``random-cd`` (default) lowers the centred discrepancy, ``lloyd`` spreads
    the points (scipy.stats.qmc).  Coded units run from -1 to 1.
    """
    names = _check_factors(factors, 1, "Latin hypercube")
    if int(n) < 2:
        raise ValueError(f"A Latin hypercube needs n >= 2 runs. Got {n}.")
    sampler = _qmc().LatinHypercube(d=len(names), optimization=optimization, rng=np.random.default_rng(seed))
    unit = sampler.random(int(n))
    info = {"seed": seed, "optimization": optimization, "centered_discrepancy": float(_qmc().discrepancy(unit))}
    return Design("latin_hypercube", names, 2.0 * unit - 1.0, ["sample"] * int(n), info)


def foldover(base: Design) -> Design:
    """Full foldover (pydoe ``fold``): the base plus its mirror image.

    Doubles the runs.  A folded resolution III design (Plackett-Burman) becomes
    resolution IV: main effects are freed from two-factor interactions.
    """
    cube = base.two_level_part()
    if len(cube) == 0:
        raise ValueError(f"foldover needs a two-level base design; {base.family!r} has none.")
    mirrored = _pydoe().fold(cube)[len(cube):]
    info = dict(base.info)
    info.update({"base_family": base.family, "base_runs": base.n_runs, "resolution": 4,
                 "aliasing": "main effects clear of two-factor interactions"})
    return Design(f"{base.family}+foldover", list(base.factors), np.vstack([base.coded, mirrored]),
                  list(base.point_kind) + ["foldover"] * len(mirrored), info)
