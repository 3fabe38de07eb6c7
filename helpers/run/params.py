"""Checks of notebook parameters: one rule per parameter, one-line errors.

Every notebook calls :func:`validate` right after its parameters cell, and the pipeline
calls :func:`check` on the values it is about to inject before it runs anything, so a bad
value stops a run at once with a message naming the parameter, its value and what is
allowed::

    ParameterError: n_episodes = -3 is not allowed in 04_reward_warm_start.ipynb: n_episodes must be a whole number >= 1
"""

import ast
import difflib
from functools import partial

from helpers.run.rules import (
    A2C,
    BETAS,
    COUNT,
    FLAG,
    FOLDER,
    GAN,
    ITERATION_LIST,
    LAMBDA_LIST,
    LAYER_LIST,
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    OPTIONAL_COUNT,
    OPTIONAL_INDEX,
    PAIR_LIST,
    POSITIVE,
    Q_LEARNING,
    QUARTERS,
    SCHEDULER,
    SEED,
    SEED_LIST,
    SIZE_LIST,
    UNIT_CLOSED,
    UNIT_HALF_OPEN,
    WORLD,
    WORLD_LIST,
    ParameterError,
    Rule,
    a2c_settings,
    channel_names,
    conditional_families,
    is_int,
    is_real,
    names_from,
    warm_start_relations,
)

# notebook -> {parameter: rule}; every parameter of every parameters cell has one (tested)
RULES = {
    "01_data_collection.ipynb": dict(
        data_dir=FOLDER, results_dir=FOLDER, tasks_per_edge=COUNT, seed=SEED, spare=NON_NEGATIVE, **Q_LEARNING
    ),
    "02_reward_gan.ipynb": dict(
        input_dir=FOLDER, data_dir=FOLDER, results_dir=FOLDER, instance_noise=NON_NEGATIVE, gan_seeds=SEED_LIST, **GAN
    ),
    "03_policy_gan.ipynb": dict(
        input_dir=FOLDER,
        data_dir=FOLDER,
        results_dir=FOLDER,
        figure_iterations=ITERATION_LIST,
        n_heldout_per_edge=COUNT,
        **GAN,
    ),
    "04_reward_warm_start.ipynb": dict(
        input_dir=FOLDER,
        results_dir=FOLDER,
        seed=SEED,
        n_repeats=COUNT,
        n_boot=COUNT,
        smooth_window=COUNT,
        example_repeat=OPTIONAL_INDEX,
        **Q_LEARNING,
    ),
    "05_a2c_warm_start.ipynb": dict(
        input_dir=FOLDER,
        results_dir=FOLDER,
        seed=SEED,
        n_maps=COUNT,
        runs_per_arm=COUNT,
        n_episodes=COUNT,
        warm_start=NON_NEGATIVE_INT,
        settings_names=names_from(a2c_settings, "setting names"),
        primary_settings=names_from(a2c_settings, "setting names"),
        **A2C,
        n_boot=COUNT,
        check_maps=COUNT,
        check_episodes=COUNT,
        heldout_maps=COUNT,
        workers=COUNT,
    ),
    "06_conditional_generators.ipynb": dict(
        input_dir=FOLDER,
        data_dir=FOLDER,
        results_dir=FOLDER,
        world=WORLD,
        seed=SEED,
        train_sizes=SIZE_LIST,
        collect_seed=SEED,
        q_episodes=COUNT,
        n_heldout=QUARTERS,
        n_validation=QUARTERS,
        heldout_seed_base=SEED,
        n_confirm=QUARTERS,
        confirm_seed_base=SEED,
        k_samples=COUNT,
        n_boot=COUNT,
        latent_dim=COUNT,
        trunk=LAYER_LIST,
        dropout_rate=UNIT_HALF_OPEN,
        leak=NON_NEGATIVE,
        bn_momentum=UNIT_HALF_OPEN,
        batch_size=COUNT,
        disc_units=LAYER_LIST,
        gan_learning_rate=POSITIVE,
        gan_iterations=COUNT,
        recon_weight=NON_NEGATIVE,
        mismatch_weight=UNIT_CLOSED,
        gumbel_tau=POSITIVE,
        vae_learning_rate=POSITIVE,
        vae_iterations=COUNT,
        kl_weight=NON_NEGATIVE,
        supervised_learning_rate=POSITIVE,
        supervised_iterations=COUNT,
        roster_size=QUARTERS,
        n_resamples=COUNT,
        tie_breaks=names_from(lambda: {"random", "first"}, "tie-break rules"),
        label_families=names_from(
            lambda: {"cgan_det", "cgan_stoch", "cvae", "vae", "supervised", "same_build_cgan", "same_build_cvae"},
            "MLP model names",
        ),
        conv_trunks=Rule(
            "a list of distinct conv trunks from ['fcn', 'vin'] (may be empty)",
            lambda v: isinstance(v, (list, tuple)) and len(set(v)) == len(v) and set(v) <= {"fcn", "vin"},
        ),
        fcn_families=names_from(conditional_families, "conditional families"),
        vin_families=names_from(conditional_families, "conditional families"),
        fcn_sizes=PAIR_LIST,
        vin_sizes=PAIR_LIST,
        vin_q=COUNT,
        sizing_iterations=COUNT,
        conv_iterations=COUNT,
        conv_learning_rate=POSITIVE,
        curve_passes=COUNT,
        workers=COUNT,
    ),
    "07_generators_in_use.ipynb": dict(
        input_dir=FOLDER,
        results_dir=FOLDER,
        seed=SEED,
        conditional_size=COUNT,
        n_maps=COUNT,
        search_seeds=COUNT,
        budget=COUNT,
        n_sampled=NON_NEGATIVE_INT,
        sigma0=POSITIVE,
        random_batch=COUNT,
        several=POSITIVE,
        runs_per_arm=COUNT,
        latent_budget=COUNT,
        lambdas=LAMBDA_LIST,
        n_sweep_maps=COUNT,
        sweep_runs=COUNT,
        disc_every=COUNT,
        confirm_maps=COUNT,
        confirm_runs=COUNT,
        settings_names=names_from(a2c_settings, "setting names"),
        goal_settings=names_from(a2c_settings, "setting names"),
        n_episodes=COUNT,
        warm_start=NON_NEGATIVE_INT,
        **A2C,
        n_boot=COUNT,
        workers=COUNT,
    ),
    "08_sweeps.ipynb": dict(
        input_dir=FOLDER,
        data_dir=FOLDER,
        results_dir=FOLDER,
        scheduler=SCHEDULER,
        n_workers=OPTIONAL_COUNT,
        experiment_seeds=SEED_LIST,
        n_repeats=COUNT,
        q_episodes=COUNT,
        a2c_settings=names_from(a2c_settings, "setting names"),
        a2c_seeds=SEED_LIST,
        n_maps=COUNT,
        runs_per_arm=COUNT,
        a2c_episodes=COUNT,
        warm_start=NON_NEGATIVE_INT,
        n_boot=COUNT,
        seed=SEED,
    ),
    "09_warm_start_channels.ipynb": dict(
        input_dir=FOLDER,
        results_dir=FOLDER,
        seed=SEED,
        conditional_size=COUNT,
        n_maps=COUNT,
        runs_per_arm=COUNT,
        secondary_maps=COUNT,
        secondary_runs=COUNT,
        settings_names=names_from(a2c_settings, "setting names"),
        sources=names_from(partial(channel_names, "SOURCES"), "warm-policy sources"),
        primary_sources=names_from(partial(channel_names, "SOURCES"), "warm-policy sources"),
        channels=names_from(partial(channel_names, "CHANNELS"), "channels"),
        primary_channels=names_from(partial(channel_names, "CHANNELS"), "channels"),
        pool_size=Rule("a whole number >= 2 (generator samples per run)", lambda v: is_int(v) and v >= 2),
        patiences=Rule(
            "a non-empty list of whole numbers >= 1 (episodes)",
            lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and all(is_int(x) and x >= 1 for x in v),
        ),
        primary_outcomes=names_from(lambda: {"solved", "rmst"}, "outcomes"),
        rho_bar=POSITIVE,
        c_bar=POSITIVE,
        distil_steps=COUNT,
        distil_lr=POSITIVE,
        prior_every=COUNT,
        n_sweep_maps=COUNT,
        sweep_runs=COUNT,
        betas=BETAS,
        decay_lengths=Rule(
            "a non-empty list of whole numbers >= 1 (episodes)",
            lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and all(is_int(x) and x >= 1 for x in v),
        ),
        lambdas=Rule(
            "a non-empty list of numbers > 0 (discriminator weights)",
            lambda v: isinstance(v, (list, tuple)) and len(v) > 0 and all(is_real(x) and x > 0 for x in v),
        ),
        disc_every=COUNT,
        confirm_candidates=COUNT,
        confirm_maps=COUNT,
        confirm_runs=COUNT,
        confirm2_candidates=COUNT,
        confirm2_maps=COUNT,
        n_episodes=COUNT,
        warm_start=COUNT,
        **A2C,
        kl_every=COUNT,
        n_boot=COUNT,
        workers=COUNT,
        sibling_supervised=Rule(
            "a model name of notebook 06 (models/conditional/<name>_<conditional_size>.keras)",
            lambda v: isinstance(v, str) and v.strip() != "" and "/" not in v,
        ),
    ),
    "10_harder_world.ipynb": dict(
        results_dir=FOLDER,
        seed=SEED,
        worlds=WORLD_LIST,
        learning_rate=POSITIVE,
        kl_weight=NON_NEGATIVE,
        **dict.fromkeys(("n_train", "n_validation", "n_heldout"), QUARTERS),
        **dict.fromkeys(("k_samples", "latent_dim", "batch_size", "iterations", "mlp_iterations", "workers"), COUNT),
        **dict.fromkeys(
            ("fcn_layers", "fcn_channels", "vin_k", "vin_channels", "vin_q", "n_boot", "n_resamples"), COUNT
        ),
        data_dir=FOLDER,
        xla=FLAG,
    ),
    "11_harder_warm_starts.ipynb": dict(
        input_dir=FOLDER,
        results_dir=FOLDER,
        seed=SEED,
        worlds=WORLD_LIST,
        n_maps=QUARTERS,
        n_choice=QUARTERS,
        settings_names=names_from(a2c_settings, "setting names"),
        betas=BETAS,
        distil_steps=COUNT,
        distil_lr=POSITIVE,
        n_episodes=COUNT,
        **A2C,
        **dict.fromkeys(("n_boot", "n_resamples", "workers"), COUNT),
    ),
}


# checks that involve two parameters: (notebook, names, test, what must hold)
RELATIONS = [
    (
        "04_reward_warm_start.ipynb",
        ("example_repeat", "n_repeats"),
        lambda r, n: r is None or r < n,
        "example_repeat must be None or smaller than n_repeats",
    ),
    *warm_start_relations("05_a2c_warm_start.ipynb"),
    (
        "05_a2c_warm_start.ipynb",
        ("primary_settings", "settings_names"),
        lambda p, s: set(p) <= set(s),
        "every name in primary_settings must also be in settings_names",
    ),
    *warm_start_relations("07_generators_in_use.ipynb"),
    (
        "07_generators_in_use.ipynb",
        ("latent_budget", "n_episodes"),
        lambda b, n: b < n,
        "latent_budget must be smaller than n_episodes (its episodes are charged to the run)",
    ),
    (
        "07_generators_in_use.ipynb",
        ("goal_settings", "settings_names"),
        lambda g, s: set(g) <= set(s),
        "every name in goal_settings must also be in settings_names",
    ),
    *warm_start_relations("08_sweeps.ipynb", episodes="a2c_episodes", replay=False),
    *warm_start_relations("09_warm_start_channels.ipynb"),
    (
        "09_warm_start_channels.ipynb",
        ("secondary_runs", "runs_per_arm"),
        lambda s, r: s <= r,
        "secondary_runs must not exceed runs_per_arm (the secondary cells run the first reps of the same seeds)",
    ),
    (
        "09_warm_start_channels.ipynb",
        ("secondary_maps", "n_maps"),
        lambda s, n: s <= n,
        "secondary_maps must not exceed n_maps (the secondary cells run the first target maps)",
    ),
    (
        "09_warm_start_channels.ipynb",
        ("primary_sources", "sources"),
        lambda p, s: set(p) <= set(s),
        "every name in primary_sources must also be in sources",
    ),
    (
        "09_warm_start_channels.ipynb",
        ("primary_channels", "channels"),
        lambda p, c: set(p) <= set(c),
        "every name in primary_channels must also be in channels",
    ),
    (
        "09_warm_start_channels.ipynb",
        ("primary_channels", "primary_sources"),
        lambda c, s: len(c) > 0 and len(s) > 0,
        "primary_channels and primary_sources must each name at least one (the primary endpoints)",
    ),
    (
        "09_warm_start_channels.ipynb",
        ("confirm_maps", "confirm_candidates"),
        lambda m, c: m <= c,
        "confirm_maps must not exceed confirm_candidates (they are chosen among the candidates)",
    ),
    (
        "09_warm_start_channels.ipynb",
        ("confirm2_maps", "confirm2_candidates"),
        lambda m, c: m <= c,
        "confirm2_maps must not exceed confirm2_candidates (they are chosen among the candidates)",
    ),
    (
        "06_conditional_generators.ipynb",
        ("roster_size", "train_sizes"),
        lambda r, t: r in t,
        "roster_size must be one of train_sizes (its models are a point of the data curve)",
    ),
]


def _notebook(name):
    return name if name.endswith(".ipynb") else f"{name}.ipynb"


def check(notebook, values):
    """Raise :class:`ParameterError` (one line) for the first value in ``values`` that breaks its
    notebook's rules; names without a rule are unknown parameters and an error too."""
    notebook = _notebook(notebook)
    rules = RULES[notebook]
    for name, value in values.items():
        if name not in rules:
            raise ParameterError(f"{notebook} has no parameter {name!r}; its parameters are {', '.join(rules)}")
        if not rules[name].ok(value):
            raise ParameterError(
                f"{name} = {value!r} is not allowed in {notebook}: {name} must be {rules[name].allowed}"
            )
    for nb, names, test, what in RELATIONS:
        if nb == notebook and all(n in values for n in names):
            args = [values[n] for n in names]
            if not test(*args):
                shown = ", ".join(f"{n} = {v!r}" for n, v in zip(names, args))
                raise ParameterError(f"{shown} is not allowed in {notebook}: {what}")


def validate(notebook, namespace):
    """Check every parameter of ``notebook`` as found in ``namespace`` (a notebook's ``globals()``).

    Called from each notebook's first code cell after the parameters; raises
    :class:`ParameterError` with a one-line message, before any work is done, then checks
    that the notebook's upstream artifacts exist and are readable (a one-line
    :class:`helpers.artifacts.ArtifactError` naming the notebook that makes a missing one).
    """
    notebook = _notebook(notebook)
    for name in sorted(injected_names(namespace) - set(RULES[notebook])):
        close = difflib.get_close_matches(name, RULES[notebook], n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(
            f"{notebook} has no parameter {name!r}{hint}; its parameters are {', '.join(RULES[notebook])}"
        )
    missing = [name for name in RULES[notebook] if name not in namespace]
    if missing:
        raise ParameterError(f"{notebook}: parameters {missing} are not defined; run the parameters cell first")
    check(notebook, {name: namespace[name] for name in RULES[notebook]})
    if "input_dir" in namespace:
        from helpers.artifacts import check_inputs

        check_inputs(notebook, namespace["input_dir"], values=namespace)


def injected_names(namespace):
    """The names papermill injected into a notebook (its cell that starts with ``# Parameters``), read
    from IPython's input history ``In`` in ``namespace``; empty outside IPython. Papermill itself only
    warns about a name the notebook does not declare, and runs on with the default."""
    names = set()
    for source in namespace.get("In") or ():
        if isinstance(source, str) and source.lstrip().startswith("# Parameters"):
            try:
                body = ast.parse(source).body
            except SyntaxError:
                continue
            names.update(
                t.id for node in body if isinstance(node, ast.Assign) for t in node.targets if isinstance(t, ast.Name)
            )
    return names
