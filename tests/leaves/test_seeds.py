"""The named seed streams (helpers/seeds.py) give exactly the literal offsets they replaced, so every
result stays bit-identical, and no literal offset is left outside the table."""

import json
import re

import numpy as np
import pytest

from helpers.paths import ROOT
from helpers.seeds import STREAMS, stream

# name: what its call sites wrote before the table (``seed`` as they had it)
LITERAL = {
    "A2C initial weights": lambda seed: [seed, 1],
    "greedy tie-breaks": lambda seed: [seed, 1],
    "optimal-policy tie-breaks": lambda seed: [seed, 1],
    "target maps": lambda seed: [seed, 5],
    "run seeds": lambda seed: [seed, 6],
    "real policies": lambda seed: [seed, 7],
    "conditional minibatches": lambda seed: [seed, 7],
    "random policies": lambda seed: [seed, 8],
    "choice check maps": lambda seed: [seed, 9],
    "held-out check maps": lambda seed: [seed, 10],
    "oracle policies": lambda seed: [seed, 11],
    "CMA-ES draws": lambda seed: [*seed, 11],
    "sampled episodes": lambda seed: [*seed, 12],
    "random search": lambda seed: [*seed, 13],
    "cGAN warm policies": lambda seed: seed + 1,
    "cVAE warm policies": lambda seed: seed + 2,
    "supervised warm policy": lambda seed: seed + 3,
    "GAN samples": lambda seed: seed + 1,
    "resampling baseline": lambda seed: seed + 2,
    "independent baseline": lambda seed: seed + 3,
    "validation samples": lambda seed: seed + 11,
    "validation bootstrap": lambda seed: seed + 12,
    "held-out samples": lambda seed: seed + 21,
    "baseline policies": lambda seed: seed + 22,
    "held-out bootstrap": lambda seed: seed + 23,
    "unconditional GAN samples": lambda seed: seed + 24,
    "oracle samples": lambda seed: seed + 25,
    "training-set samples": lambda seed: seed + 31,
    "paired comparisons": lambda seed: seed + 41,
    "confirmation samples": lambda seed: seed + 51,
    "confirmation bootstrap": lambda seed: seed + 52,
    "validation maps": lambda seed: seed + 500_000,
    "weight sweep": lambda seed: seed + 1,
    "regulariser confirmation": lambda seed: seed + 3,
    "first confirmation": lambda seed: seed + 2,
    "second confirmation": lambda seed: seed + 4,
    "mirrored selection": lambda seed: seed + 6,
    "resampling pools": lambda seed: seed + 30,
    "sweep resampling pools": lambda seed: seed + 31,
    "second supervised seed": lambda seed: seed + 61,
}
SEEDS = (0, 7, 2018, np.int64(2019), 2**32 - 1)
PAIRS = ((2018, 0), (7, 99))  # (optimiser seed, map) of the latent search
# a generator or SeedSequence fed a list literal, "seed + 1", "[seed, 1]": what the table replaced
LITERAL_OFFSET = re.compile(r"default_rng\(\[(?!\*stream)|SeedSequence\(\[|\bseed \+ \d|\[(int\()?seed\)?, \d")


def seeds_of(name):
    return PAIRS if name in ("CMA-ES draws", "sampled episodes", "random search") else SEEDS


def test_every_stream_is_checked_against_its_literal():
    assert set(LITERAL) == set(STREAMS)


@pytest.mark.parametrize("name", sorted(STREAMS))
def test_each_stream_is_the_literal_offset_it_replaced(name):
    for seed in seeds_of(name):
        new, old = stream(seed, name), LITERAL[name](seed)
        assert new == old and type(new) is type(old), (name, seed, new, old)
        if isinstance(old, list):  # the same draws, and the same SeedSequence state
            assert np.array_equal(
                np.random.default_rng(new).integers(2**32, size=8), np.random.default_rng(old).integers(2**32, size=8)
            )
            assert np.array_equal(
                np.random.SeedSequence(new).generate_state(4), np.random.SeedSequence(old).generate_state(4)
            )


def test_a_restarted_search_extends_its_stream_as_before():
    for s, m in PAIRS:
        assert [*stream((m, s)[::-1], "CMA-ES draws"), 3] == [s, m, 11, 3]


def test_an_unknown_stream_names_the_table():
    with pytest.raises(KeyError, match="helpers.seeds.STREAMS"):
        stream(1, "no such stream")


def code():
    """(where, code) of every module of helpers/ but the table, and of every notebook's code cells, comments
    left out (they may say how a stream is made)."""
    for path in sorted((ROOT / "helpers").rglob("*.py")):
        if path.name != "seeds.py":
            yield str(path.relative_to(ROOT)), path.read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for i, cell in enumerate(json.loads(path.read_text())["cells"]):
            if cell["cell_type"] == "code":
                lines = "".join(cell["source"]).splitlines()
                yield f"{path.relative_to(ROOT)} cell {i}", "\n".join(line.split("#")[0] for line in lines)


def test_no_literal_offset_outside_the_table():
    found = [
        f"{where}: {line.strip()}"
        for where, text in code()
        for line in text.splitlines()
        if LITERAL_OFFSET.search(line)
    ]
    assert not found, "name these streams in helpers/seeds.py:\n" + "\n".join(found)


def test_every_stream_is_used():
    text = "\n".join(t for _, t in code())
    built = ("choice check maps", "held-out check maps")  # protocol.check_maps names them f"{which} check maps"
    unused = [name for name in STREAMS if f'"{name}"' not in text and f"'{name}'" not in text and name not in built]
    assert not unused, f"streams no code uses: {unused}"
