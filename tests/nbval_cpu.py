"""Which committed nbval references this machine's quick run is compared with.

TensorFlow's CPU kernels round differently on another kind of CPU: from the same inputs (the same
tasks.npz bytes), the quick profile's GAN weights on an AMD EPYC of family 26, model 2 differ from those of
the machine that made tests/nbval_reference/, and every number trained from them follows. So a reference
set holds the bytes of one kind of CPU (:func:`helpers.run.provenance.cpu_kind`):

- ``tests/nbval_reference_cpus/<kind>/``: the set of that kind;
- ``tests/nbval_reference/``: the set of the kind its ``CPU.txt`` names, and of any kind without its own set.

A machine compares with its own kind's set, else with the default one; `make refresh-references` writes the
set of this machine's kind (the default one only on the kind it names). Every set must be current with the
notebooks (tests/run/test_nbval_reference.py): a set that cannot be refreshed on this machine is deleted, not
left stale. ``python -m tests.nbval_cpu`` prints the folder to compare with; ``--own``, the folder to refresh.
"""

import sys

from helpers.paths import ROOT
from helpers.run.provenance import cpu_kind

DEFAULT = ROOT / "tests" / "nbval_reference"
OTHERS = ROOT / "tests" / "nbval_reference_cpus"


def default_kind():
    """The CPU kind the default set was made on (the first word of its CPU.txt)."""
    return (DEFAULT / "CPU.txt").read_text().split()[0]


def reference_dir(kind=None):
    """The reference set a machine of ``kind`` (this one's by default) compares with."""
    own = OTHERS / (kind or cpu_kind())
    return own if own.is_dir() else DEFAULT


def own_dir(kind=None):
    """Where `make refresh-references` on a machine of ``kind`` writes: the default set only on its own kind."""
    kind = kind or cpu_kind()
    return DEFAULT if kind == default_kind() else OTHERS / kind


def all_dirs():
    return [DEFAULT, *sorted(p for p in OTHERS.glob("*") if p.is_dir())]


if __name__ == "__main__":
    print((own_dir() if "--own" in sys.argv[1:] else reference_dir()).relative_to(ROOT).as_posix())
