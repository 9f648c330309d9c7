"""Design of experiments: plans in coded units and their mapping to natural units.

Pure numerics: nothing here knows of YADE, files or the store.
"""
from doe.coding import FactorSpace, to_coded, to_natural
from doe.designs import (
    Design, alias_structure, augment_to_ccd, box_behnken, central_composite, defining_words, definitive_screening,
    foldover, fractional_factorial, full_factorial, latin_hypercube, plackett_burman, rotatable_alpha,
)

__all__ = [
    "Design", "FactorSpace", "alias_structure", "augment_to_ccd", "box_behnken", "central_composite",
    "defining_words", "definitive_screening", "foldover", "fractional_factorial", "full_factorial", "latin_hypercube",
    "plackett_burman", "rotatable_alpha", "to_coded", "to_natural",
]
