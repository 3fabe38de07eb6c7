"""The stages of the pipeline: one notebook each, in order, with what makes its quick run small.

Every other value comes from the notebook's own cell tagged ``parameters``
(:func:`parameters_cell` reads it without running anything).
"""

import ast
import difflib
import json

from helpers.paths import ROOT, relative, repo_path

NOTEBOOK_DIR = ROOT / "notebooks"

# The stages, in order: notebook -> {"quick": parameters that make it small}. Nothing else:
# every other value comes from the notebook's own parameters cell.
NOTEBOOKS = {
    "01_data_collection.ipynb": {"quick": dict(tasks_per_edge=6)},
    # 200 iterations: the stage trains four GANs (two settings x two seeds), at 300 two thirds of its quick run
    "02_reward_gan.ipynb": {"quick": dict(iterations=200, gan_seeds=[2018, 2019])},
    "03_policy_gan.ipynb": {"quick": dict(iterations=300)},
    "04_reward_warm_start.ipynb": {"quick": dict(n_repeats=6, n_episodes=300, n_boot=500)},
    "05_a2c_warm_start.ipynb": {
        "quick": dict(
            n_maps=4,
            runs_per_arm=2,
            n_episodes=40,
            warm_start=15,
            n_boot=200,
            check_maps=4,
            check_episodes=20,
            heldout_maps=4,
        )
    },
    "06_conditional_generators.ipynb": {
        "quick": dict(
            train_sizes=[80, 160],
            roster_size=160,
            q_episodes=300,
            n_heldout=100,
            n_validation=40,
            n_confirm=100,
            n_boot=200,
            n_resamples=999,
            gan_iterations=40,
            vae_iterations=40,
            supervised_iterations=40,
            label_families=["cvae"],
            conv_trunks=["vin"],
            vin_families=["cvae", "cvae_prior"],
            vin_sizes=[[3, 8]],
            vin_q=4,
            sizing_iterations=20,
            conv_iterations=40,
            batch_size=32,  # minibatches of the paper's 256 were half of this stage's quick run (17 trainings)
        )
    },
    "07_generators_in_use.ipynb": {
        "quick": dict(
            conditional_size=160,
            n_maps=4,
            search_seeds=2,
            budget=100,
            runs_per_arm=2,
            n_episodes=40,
            warm_start=15,
            n_boot=200,
            latent_budget=10,
            n_sweep_maps=2,
            sweep_runs=1,
            confirm_maps=3,
            confirm_runs=1,
        )
    },
    "08_sweeps.ipynb": {
        "quick": dict(
            n_workers=2,
            experiment_seeds=[1, 2],
            n_repeats=4,
            q_episodes=200,
            a2c_seeds=[1, 2],
            n_maps=2,
            runs_per_arm=1,
            a2c_episodes=20,
            warm_start=5,
            n_boot=200,
        )
    },
    "09_warm_start_channels.ipynb": {
        "quick": dict(
            conditional_size=160,
            n_maps=2,
            runs_per_arm=1,
            secondary_maps=2,
            n_episodes=30,
            warm_start=10,
            distil_steps=50,
            n_sweep_maps=2,
            sweep_runs=1,
            decay_lengths=[10],
            patiences=[3],
            pool_size=3,
            kl_every=5,
            confirm_candidates=40,
            confirm_maps=3,
            confirm_runs=2,
            confirm2_candidates=40,
            confirm2_maps=3,
            n_boot=200,
            workers=1,
        )
    },
    "10_harder_world.ipynb": {
        "quick": dict(
            worlds=["16x16/28"],
            n_train=160,
            n_validation=40,
            n_heldout=40,
            k_samples=4,
            batch_size=32,
            iterations=20,
            mlp_iterations=20,
            fcn_layers=2,
            fcn_channels=4,
            vin_k=3,
            vin_channels=8,
            vin_q=4,
            n_boot=200,
            n_resamples=999,
        )
    },
    "11_harder_warm_starts.ipynb": {
        "quick": dict(
            worlds=["16x16/28"],  # the one world notebook 10's quick run trains
            n_maps=8,
            n_choice=4,
            settings_names=["plain_sgd_sampled"],
            distil_steps=10,
            n_episodes=30,
            n_boot=200,
            n_resamples=999,
        )
    },
}


class PipelineError(RuntimeError):
    """Bad input to the pipeline: a one-line message, printed before anything runs."""


def tagged_source(path, tag):
    """The source of the one cell tagged ``tag`` in the notebook at ``path``."""
    import nbformat

    nb = nbformat.read(str(path), as_version=4)
    cells = [c for c in nb.cells if tag in c.metadata.get("tags", [])]
    if len(cells) != 1:
        raise PipelineError(f"{relative(path)} needs exactly one cell tagged {tag!r} (has {len(cells)})")
    return cells[0].source


def parameters_cell(path):
    """{name: value} assigned in the notebook's cell tagged ``parameters`` (literals only)."""
    values = {}
    for node in ast.parse(tagged_source(path, "parameters")).body:
        if isinstance(node, ast.Assign):
            for target in node.targets:
                values[target.id] = ast.literal_eval(node.value)
    return values


def code_cells(path):
    """The code cells of the notebook at ``path``, papermill's injected parameters left out, each as its syntax
    tree: a comment or a line break does not change what a cell runs (a cell that is not plain Python is
    compared as text)."""
    cells = json.loads(repo_path(path).read_text())["cells"]
    return [
        _code("".join(c["source"]))
        for c in cells
        if c["cell_type"] == "code" and "injected-parameters" not in c.get("metadata", {}).get("tags", [])
    ]


def _code(source):
    try:
        return ast.dump(ast.parse(source))
    except SyntaxError:
        return source


def changed_code_cells(executed, source):
    """(how many code cells of the notebook ``source`` the executed copy ``executed`` ran differently, how many
    code cells ``source`` has): 0 changed means the copy ran the notebook's code as it is now."""
    now, then = code_cells(source), code_cells(executed)
    kept = sum(block.size for block in difflib.SequenceMatcher(None, now, then, autojunk=False).get_matching_blocks())
    return max(len(now), len(then)) - kept, len(now)  # aligned in order: an inserted or removed cell counts once
