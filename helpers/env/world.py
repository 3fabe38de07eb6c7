"""The world a task lives in: the map's side and its number of holes, and what follows from them.

The dissertation's world is 8x8 with 7 holes (:data:`DEFAULT`); notebooks 01-05 keep it. A world fixes
the number of states, the reward vector's layout (one-hot s | a | s', so 2 * states + 4 features) and
the step caps. A cap declared for the 8x8 world (the 100-step episode, the 64-move walk, the 40-move
solve check) is scaled with the number of states (:meth:`World.cap`): a walk or an episode that may
visit a given share of the 64 cells may visit the same share of a larger map's cells. A count that must
cross the map (a VIN's value-iteration steps) is scaled with the side (:meth:`World.span`).
"""

import math
from dataclasses import dataclass

import numpy as np

from helpers.env.maps import N_HOLES, SIZE, max_holes
from helpers.env.rewards import n_features

DEFAULT_STATES = SIZE * SIZE  # the world every cap below is declared for


@dataclass(frozen=True)
class World:
    """A square FrozenLake world: ``size`` cells a side and ``holes`` holes per map."""

    size: int = SIZE
    holes: int = N_HOLES

    def __post_init__(self):
        if not isinstance(self.size, int) or self.size < 2:
            raise ValueError(f"world size {self.size!r} is not an integer of at least 2: give the map's side, e.g. 16")
        if not isinstance(self.holes, int) or not 0 <= self.holes <= max_holes(self.size):
            raise ValueError(
                f"{self.holes!r} holes do not fit a {self.size}x{self.size} map: "
                f"use 0..{max_holes(self.size)}, so that S, G and a path between them remain"
            )

    @property
    def n_states(self) -> int:
        return self.size * self.size

    @property
    def n_features(self) -> int:
        """Length of a reward vector [w_s | w_a | w_s'] (132 in the default world)."""
        return n_features(self.n_states)

    def cap(self, steps_8x8: int) -> int:
        """A step cap declared for the 8x8 world, scaled by this world's number of states (rounded up)."""
        return math.ceil(steps_8x8 * self.n_states / DEFAULT_STATES)

    def span(self, steps_8x8: int) -> int:
        """A count declared for the 8x8 world that must cover a distance across the map (a VIN's
        value-iteration steps, one cell each), scaled by this world's side (rounded up)."""
        return math.ceil(steps_8x8 * self.size / SIZE)

    def holds(self, maps) -> bool:
        """Whether every map of a stack (n, side, side) is of this world: its side, and this many holes each."""
        maps = np.asarray(maps)
        return maps.shape[1:] == (self.size, self.size) and bool(np.all((maps == "H").sum(axis=(1, 2)) == self.holes))

    @classmethod
    def parse(cls, text: str) -> "World":
        """A world from its name in a parameters cell, "16x16/28" (side x side / holes)."""
        try:
            sides, holes = str(text).split("/")
            rows, cols = sides.lower().split("x")
            size, n_holes = int(rows), int(holes)
        except ValueError:
            raise ValueError(f"world {text!r} is not of the form SIDExSIDE/HOLES: write e.g. '16x16/28'") from None
        if int(cols) != size:
            raise ValueError(f"world {text!r} is not square: write the same side twice, e.g. '16x16/28'")
        return cls(size, n_holes)


DEFAULT = World()
