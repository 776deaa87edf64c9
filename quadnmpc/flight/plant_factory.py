"""The plant a flight's options name: the model's own (plants.py) or RotorPy's (rotorpy_plant.py,
imported only when flown: RotorPy is a heavy import)."""
from __future__ import annotations

import numpy as np

from ..codegen.config import Config
from .closed_loop import Plant
from .plants import PlantOptions, Simulator


def make_plant(cfg: Config, x0: np.ndarray, options: PlantOptions = PlantOptions()) -> Plant:
    """The plant the options name, validated."""
    if options.kind == "rotorpy":
        options.validate(cfg.delta)
        from .rotorpy_plant import RotorpyPlant
        return RotorpyPlant(cfg, x0, options)
    return Simulator(cfg, x0, options)
