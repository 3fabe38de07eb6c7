"""The vocabulary of parameter rules: :class:`Rule` (what is allowed, and a test), the one-line
:class:`ParameterError`, and the rules that several notebooks' parameters share. The table of which
parameter follows which rule is :data:`helpers.run.params.RULES`."""

import numbers


class ParameterError(ValueError):
    """A notebook parameter has a value the notebook cannot use, or is not a parameter at all."""

    def _render_traceback_(self):  # IPython (JupyterLab, papermill) shows this one line, not a traceback
        return [f"{type(self).__name__}: {self}"]


class Rule:
    """What a parameter may be: ``allowed`` says it in words, ``test(value)`` checks it.

    ``allowed`` may be a function that returns the words, so that a rule whose choices live in a
    module that imports TensorFlow costs that import only when its message is shown."""

    def __init__(self, allowed, test):
        self._allowed, self.test = allowed, test

    @property
    def allowed(self):
        return self._allowed() if callable(self._allowed) else self._allowed

    def ok(self, value):
        try:
            return bool(self.test(value))
        except (TypeError, ValueError):
            return False


def is_int(v):
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def is_real(v):
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


COUNT = Rule("a whole number >= 1", lambda v: is_int(v) and v >= 1)
NON_NEGATIVE_INT = Rule("a whole number >= 0", lambda v: is_int(v) and v >= 0)
SEED = Rule("a whole number >= 0 (a seed)", lambda v: is_int(v) and v >= 0)
POSITIVE = Rule("a number > 0", lambda v: is_real(v) and v > 0)
NON_NEGATIVE = Rule("a number >= 0", lambda v: is_real(v) and v >= 0)
UNIT_OPEN_CLOSED = Rule("a number in (0, 1]", lambda v: is_real(v) and 0 < v <= 1)
UNIT_CLOSED = Rule("a number in [0, 1]", lambda v: is_real(v) and 0 <= v <= 1)
UNIT_HALF_OPEN = Rule("a number in [0, 1)", lambda v: is_real(v) and 0 <= v < 1)
FLAG = Rule("True or False", lambda v: isinstance(v, bool))
FOLDER = Rule(
    "a non-empty folder path (a string, relative to the repository root)",
    lambda v: isinstance(v, str) and v.strip() != "",
)
ITERATION_LIST = Rule(
    "a list of whole numbers >= 0", lambda v: isinstance(v, (list, tuple)) and all(is_int(k) and k >= 0 for k in v)
)
SEED_LIST = Rule(
    "a non-empty list of distinct whole numbers >= 0 (seeds)",
    lambda v: (
        isinstance(v, (list, tuple)) and len(v) > 0 and len(set(v)) == len(v) and all(is_int(k) and k >= 0 for k in v)
    ),
)
SIZE_LIST = Rule(
    "a non-empty list of distinct whole numbers >= 4, each a multiple of 4 (a quarter per goal edge)",
    lambda v: (
        isinstance(v, (list, tuple))
        and len(v) > 0
        and len(set(v)) == len(v)
        and all(is_int(k) and k >= 4 and k % 4 == 0 for k in v)
    ),
)
QUARTERS = Rule(
    "a whole number >= 4 and a multiple of 4 (a quarter per goal edge)", lambda v: is_int(v) and v >= 4 and v % 4 == 0
)
LAYER_LIST = Rule(
    "a non-empty list of whole numbers >= 1 (layer widths)",
    lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and all(is_int(k) and k >= 1 for k in v),
)
PAIR_LIST = Rule(
    "a non-empty list of [whole number >= 1, whole number >= 1] pairs (candidate sizes)",
    lambda v: (
        isinstance(v, (list, tuple))
        and len(v) > 0
        and all(isinstance(p, (list, tuple)) and len(p) == 2 and all(is_int(k) and k >= 1 for k in p) for p in v)
    ),
)
OPTIONAL_INDEX = Rule("None or a whole number >= 0", lambda v: v is None or (is_int(v) and v >= 0))
OPTIONAL_COUNT = Rule("None or a whole number >= 1", lambda v: v is None or (is_int(v) and v >= 1))
SCHEDULER = Rule(
    "None or a Dask scheduler address (a non-empty string such as 'tcp://10.0.0.5:8786')",
    lambda v: v is None or (isinstance(v, str) and v.strip() != ""),
)


def is_world(v):
    """Whether ``v`` names a world as helpers.env.world.World.parse reads it ("16x16/28"); imported here, so
    that a notebook without a world parameter does not load the environment's modules."""
    from helpers.env.world import World

    return isinstance(v, str) and isinstance(World.parse(v), World)


WORLD = Rule(
    "a world 'SIDExSIDE/HOLES' that fits (helpers.env.world.World.parse), e.g. '8x8/7' or '16x16/28'", is_world
)
WORLD_LIST = Rule(
    "a non-empty list of distinct worlds 'SIDExSIDE/HOLES' that fit (helpers.env.world.World.parse), e.g. ['8x8/7', '16x16/28']",
    lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and len(set(v)) == len(v) and all(is_world(w) for w in v),
)


def names_from(choices_of, what):
    """A non-empty list of distinct names, each one of ``choices_of()``."""

    def test(v):
        choices = choices_of()
        return (
            isinstance(v, (list, tuple))
            and len(v) > 0
            and len(set(v)) == len(v)
            and all(isinstance(x, str) and x in choices for x in v)
        )

    return Rule(lambda: f"a non-empty list of distinct {what} from {sorted(choices_of())}", test)


def a2c_settings():
    """The names of the named A2C settings: the rows of helpers.experiments.a2c.protocol.NAMED_SETTINGS."""
    from helpers.experiments.a2c.protocol import NAMED_SETTINGS

    return {name for name, _, _ in NAMED_SETTINGS}


def conditional_families():
    """The conditional generator families (helpers.experiments.conditional.protocol.CONDITIONAL)."""
    from helpers.experiments.conditional.protocol import CONDITIONAL

    return set(CONDITIONAL)


def channel_names(which):
    """The names of notebook 09's warm-policy sources or channels (helpers.experiments.a2c.channels)."""
    from helpers.experiments.a2c import channels

    return set(getattr(channels, which))


Q_LEARNING = dict(
    n_episodes=COUNT, alpha=UNIT_OPEN_CLOSED, gamma=UNIT_OPEN_CLOSED, max_steps=COUNT, eps_start=UNIT_CLOSED
)
GAN = dict(
    seed=SEED,
    iterations=COUNT,
    n_samples=COUNT,
    learning_rate=POSITIVE,
    beta_1=UNIT_HALF_OPEN,
    beta_2=UNIT_HALF_OPEN,
    batch_size=COUNT,
)

A2C = dict(
    eps_start=UNIT_CLOSED,
    lr=POSITIVE,
    gamma=UNIT_OPEN_CLOSED,
    momentum=UNIT_HALF_OPEN,
    nesterov=FLAG,
    buffer_size=COUNT,
    batch_size=COUNT,
    max_train_steps=COUNT,
    max_eval_steps=COUNT,
)

LAMBDA_LIST = Rule(
    "a non-empty list of numbers >= 0 that includes 0 (standard A2C)",
    lambda v: isinstance(v, (list, tuple)) and 0 in v and all(is_real(x) and x >= 0 for x in v),
)

BETAS = Rule(
    "a non-empty list of numbers > 0 (prior weights)",
    lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and all(is_real(x) and x > 0 for x in v),
)


def warm_start_relations(notebook, episodes="n_episodes", replay=True):
    """The relations of the A2C warm-start protocol (notebooks 05, 07, 08): the warm start fits in
    the run, the real-policy control has enough training policies, and (``replay``) a batch fits
    in the replay."""
    relations = [
        (notebook, ("warm_start", episodes), lambda w, n: w <= n, f"warm_start must not exceed {episodes}"),
        (
            notebook,
            ("runs_per_arm",),
            lambda r: r <= 200,
            "runs_per_arm must be at most 200 (the real-policy control draws distinct training policies of one "
            "goal edge)",
        ),
    ]
    if replay:
        relations.append(
            (
                notebook,
                ("batch_size", "buffer_size"),
                lambda b, s: b <= s,
                "batch_size must not exceed buffer_size (a batch holds distinct transitions of the replay)",
            )
        )
    return relations
