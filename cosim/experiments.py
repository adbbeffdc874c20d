"""The paper's experiments as scans of this co-simulation: which scenarios, at which phases.

Both the studies (``cosim.studies.paper_experiments``, Figs. 8 and 9 at the defaults) and the
validation (``cosim.validation.run_sets``, the Monte Carlo beside the paper's rows) run these, so they live
here, below both (the studies use the validation's rows; the validation never imports the studies).
"""

from __future__ import annotations

import math

__all__ = ["STATIC_SCENARIOS", "MOVING_RUNS"]

STATIC_SCENARIOS = ("static-neck", "static-chest", "static-clavicle", "static-sternum")
"""The paper's four static scans (Fig. 8), one per surface."""
MOVING_RUNS = (
    ("moving-chest", 0.0),
    ("moving-chest", 0.5 * math.pi),
    ("moving-chest", math.pi),
    ("moving-chest", 1.5 * math.pi),
    ("moving-neck", 0.0),
    ("moving-neck", math.pi),
)
"""The paper's 4 chest + 2 neck moving runs (Fig. 9); the body's motion phase (rad) at the start
differs between runs (the real runs started at arbitrary phases of the second robot's cycle)."""
