"""Engineering units for people: SI values inside, MPa, GPa, kN, mm, t/h and degrees on the page and in
study files (:data:`UNIT_FACTORS`: a unit a study may write -> its factor to SI)."""
from __future__ import annotations

import math

# a unit a study file may give a value in -> the factor that takes it to SI
UNIT_FACTORS = {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "GPa": 1e9, "N": 1.0, "kN": 1e3, "m": 1.0, "mm": 1e-3,
                "kg": 1.0, "g": 1e-3, "s": 1.0, "m/s": 1.0, "N/m": 1.0, "-": 1.0, "rad": 1.0,
                "kg/m^3": 1.0, "kg/s": 1.0, "g/s": 1e-3, "W": 1.0, "deg": math.pi / 180,
                "kW": 1e3, "t/h": 1 / 3.6, "kWh/t": 3600.0, "J/kg": 1.0, "N/mm^2": 1e6, "t/m^3": 1e3,
                "t s/(h m^3)": 1 / 3.6}

# SI unit -> (threshold, scale, shown unit), largest first: the first whose threshold |value| reaches
_SCALES = {
    "Pa": [(1e9, 1e-9, "GPa"), (1e6, 1e-6, "MPa"), (1e3, 1e-3, "kPa"), (0.0, 1.0, "Pa")],
    "N": [(1e6, 1e-6, "MN"), (1e3, 1e-3, "kN"), (0.0, 1.0, "N")],
    "N/m": [(1e9, 1e-9, "GN/m"), (1e6, 1e-6, "MN/m"), (1e3, 1e-3, "kN/m"), (0.0, 1.0, "N/m")],
    "W": [(1e6, 1e-6, "MW"), (1e3, 1e-3, "kW"), (0.0, 1.0, "W")],
    "J/kg": [(1e3, 1e-3, "kJ/kg"), (0.0, 1.0, "J/kg")],
    "m": [(1.0, 1.0, "m"), (0.0, 1e3, "mm")],
    "kg/s": [(0.0, 3.6, "t/h")],
    "rad": [(0.0, 180.0 / math.pi, "°")],
}


# name suffix -> SI unit, for quantities no declaration lists (series columns): the project's naming rule
_SUFFIXES = (("_J_kg", "J/kg"), ("_N_s_m", "N s/m"), ("_N_m", "N/m"), ("_Nm", "N m"), ("_per_rad", "1/rad"), ("_kg_s", "kg/s"), ("_Pa", "Pa"), ("_N", "N"), ("_W", "W"),
             ("_rad", "rad"), ("_m", "m"))


def unit_from_name(name: str) -> str:
    """The SI unit a quantity's name ends in ('-' when none): ``axial_stress_Pa`` -> 'Pa'."""
    return next((unit for suffix, unit in _SUFFIXES if name.endswith(suffix)), "-")


def scale_for(unit: str, value: float) -> tuple[float, str]:
    """(factor, shown unit) that puts ``value`` (in the SI ``unit``) in engineering units."""
    for threshold, factor, shown in _SCALES.get(unit, []):
        if abs(value) >= threshold:
            return factor, shown
    return 1.0, unit


def engineering(value: float | int | str | None, unit: str, digits: int = 4, like: float | None = None) -> str:
    """``value`` (SI ``unit``) as text in engineering units, e.g. 1.543e7 Pa -> '15.43 MPa'; ``like``: take
    the scale of that value instead (a Delta in its target's unit)."""
    if value is None or isinstance(value, str):
        return "" if value is None else value
    if isinstance(value, bool) or not math.isfinite(float(value)):
        return str(value)
    factor, shown = scale_for(unit, float(value if like is None or not math.isfinite(like) else like))
    text = f"{float(value) * factor:.{digits}g}"
    if shown in ("°",):
        return text + shown
    return text if shown in ("-", "") else f"{text} {shown}"
