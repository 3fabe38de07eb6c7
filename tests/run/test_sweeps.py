"""Sweeps on a real 2-worker LocalCluster: results, resume, a killed worker, a raising unit,
scheduler selection."""

import json
import os
import signal
import threading
import time
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from helpers import parallel
from helpers.paths import ROOT
from helpers.run import sweeps

# the code version in the units' keys is pinned: others' edits of helpers/ while a test runs must not
# make its finished units look stale
run_sweep = partial(sweeps.run_sweep, version="test")

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning")


# ----------------------------------------------------------------------------- units (run on the workers)


def call_line(x, seed):
    """The line a unit's call leaves in the call log (from its parameters)."""
    return f"{x} {seed}"


def noisy_unit(x, seed, log=None):
    """A seeded result with a known answer; appends its parameters to ``log`` when given."""
    if log is not None:
        with open(log, "a") as f:
            f.write(call_line(x, seed) + "\n")
    return {"y": 10 * x + seed, "draw": float(np.random.default_rng(seed).random())}


def per_map_unit(x, seed):
    """A unit that returns several rows."""
    return pd.DataFrame({"map": [0, 1], "value": [x + seed, x - seed]})


def killed_once_unit(x, seed, marker):
    """Unit (x, seed) == (1, 5), and only it, writes its worker's pid to ``marker`` and waits to be
    killed; its retry (``marker`` exists) returns like the others. (One unit only: two waiting
    units could run at once on the two workers and race for the marker.)"""
    if (x, seed) == (1, 5) and not Path(marker).exists():
        tmp = Path(marker).with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(str(os.getpid()))
        tmp.rename(marker)
        time.sleep(60)
    return noisy_unit(x, seed)


def raising_unit(x, seed, flag=None):
    """Unit x == 2 divides by zero (until ``flag`` exists)."""
    if x == 2 and not (flag and Path(flag).exists()):
        return {"y": 1 / 0}
    return noisy_unit(x, seed)


GRID = sweeps.grid(x=[0, 1, 2], seed=[5, 6])


@pytest.fixture(scope="module")
def client():
    with parallel.connect(n_workers=2, announce=False) as c:
        yield c


def expected(units, fn=noisy_unit):
    return pd.DataFrame([{**u, **fn(**u)} for u in units])


def results(table):
    return table.drop(columns=["seconds"])


# ----------------------------------------------------------------------------- no cluster


def test_grid_varies_the_last_axis_fastest_and_refuses_empty_axes():
    assert sweeps.grid(a=["p", "q"], seed=np.arange(2)) == [
        {"a": "p", "seed": 0},
        {"a": "p", "seed": 1},
        {"a": "q", "seed": 0},
        {"a": "q", "seed": 1},
    ]
    assert type(sweeps.grid(seed=np.arange(1))[0]["seed"]) is int
    with pytest.raises(ValueError, match="seed"):
        sweeps.grid(a=[1], seed=[])
    with pytest.raises(ValueError, match="setting"):
        sweeps.grid(setting="dissertation")


def test_a_unit_key_changes_with_the_function_the_fixed_arguments_the_parameters_and_the_code():
    key = sweeps.unit_key(noisy_unit, {"x": 1, "seed": 2}, {"n": 3})
    assert key == sweeps.unit_key(noisy_unit, {"seed": 2, "x": 1}, {"n": 3}, version=sweeps.code_version())
    others = [
        sweeps.unit_key(per_map_unit, {"x": 1, "seed": 2}, {"n": 3}),
        sweeps.unit_key(noisy_unit, {"x": 1, "seed": 3}, {"n": 3}),
        sweeps.unit_key(noisy_unit, {"x": 1, "seed": 2}, {"n": 4}),
        sweeps.unit_key(noisy_unit, {"x": 1, "seed": 2}, {"n": np.arange(3)}),
    ]
    others.append(sweeps.unit_key(noisy_unit, {"x": 1, "seed": 2}, {"n": 3}, version="other code"))
    assert len({key, *others}) == 6


def test_a_fixed_array_is_keyed_by_its_content():
    """Notebook 08 passes tasks.npz's map seeds as a fixed argument of its reward units, and that file is not
    among the sweep's inputs: a re-collected file of the same size must still make new units."""
    seeds = np.arange(1, 301, dtype=np.int64)
    key = partial(sweeps.unit_key, noisy_unit, {"x": 1, "seed": 2}, version="test")
    assert key({"avoid_seeds": seeds}) == key({"avoid_seeds": seeds.copy()})
    recollected = seeds.copy()
    recollected[-1] += 1000
    variants = [recollected, seeds[::-1], seeds.astype(np.int32), seeds.reshape(3, 100)]
    assert len({key({"avoid_seeds": seeds})} | {key({"avoid_seeds": a}) for a in variants}) == 5


# ----------------------------------------------------------------------------- on the cluster


@pytest.mark.slow  # a real Dask cluster
def test_a_sweep_is_a_tidy_table_of_its_units_and_equals_direct_calls(client, tmp_path):
    table = run_sweep(noisy_unit, GRID, tmp_path, client, progress=False)
    assert list(table.columns) == ["x", "seed", "y", "draw", "error", "seconds"]
    pd.testing.assert_frame_equal(table[["x", "seed", "y", "draw"]], expected(GRID))
    assert table.error.isna().all() and (table.seconds >= 0).all()
    assert len(list((tmp_path / "units").glob("*.json"))) == len(GRID)
    rows = run_sweep(per_map_unit, GRID[:2], tmp_path, client, progress=False)
    assert rows[["x", "seed", "map", "value"]].values.tolist() == [
        [0, 5, 0, 5],
        [0, 5, 1, -5],
        [0, 6, 0, 6],
        [0, 6, 1, -6],
    ]


class StopAfter:
    """A progress bar that interrupts the sweep (like Ctrl-C) once ``n`` units are finished."""

    def __init__(self, n):
        self.n, self.done = n, 0

    def update(self, k=1):
        self.done += k
        if self.done >= self.n:
            raise KeyboardInterrupt


@pytest.mark.slow  # a real Dask cluster
def test_an_interrupted_sweep_resumes_and_skips_its_finished_units(client, tmp_path):
    log = tmp_path / "calls.txt"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(noisy_unit, GRID, tmp_path / "sweep", client, fixed=dict(log=str(log)), progress=StopAfter(2))
    files = sorted((tmp_path / "sweep" / "units").glob("*.json"))
    finished = {call_line(**json.loads(f.read_text())["params"]) for f in files}
    assert len(files) == len(finished) == 2
    log.write_text("")
    resumed = run_sweep(noisy_unit, GRID, tmp_path / "sweep", client, fixed=dict(log=str(log)), progress=False)
    # units the interrupted sweep had cancelled may still be finishing on the workers and log a call
    # here too, so the check is on which units ran, not on how many calls were logged
    second_calls = set(log.read_text().splitlines())
    assert resumed.attrs["resumed"] == 2 and not finished & second_calls  # the finished units were not run again
    assert second_calls == {call_line(**u) for u in GRID} - finished  # the others were
    fresh = run_sweep(noisy_unit, GRID, tmp_path / "fresh", client, fixed=dict(log=str(log)), progress=False)
    pd.testing.assert_frame_equal(results(resumed), results(fresh))


def model_unit(x, seed, model):
    """A unit whose result depends on the file it reads (a stand-in for a trained generator)."""
    return {"y": float(Path(model).read_text()) * x + seed}


@pytest.mark.slow  # a real Dask cluster
def test_a_changed_input_file_reruns_every_unit_that_reads_it(client, tmp_path):
    model = tmp_path / "generator.txt"
    model.write_text("1.0")
    units, folder = GRID[:3], tmp_path / "sweep"
    first = run_sweep(model_unit, units, folder, client, fixed=dict(model=str(model)), progress=False, inputs=[model])
    again = run_sweep(model_unit, units, folder, client, fixed=dict(model=str(model)), progress=False, inputs=[model])
    assert again.attrs["resumed"] == 3 and again.y.tolist() == first.y.tolist()
    model.write_text("2.0")  # retrained upstream: same path, same arguments, new bytes
    retrained = run_sweep(
        model_unit, units, folder, client, fixed=dict(model=str(model)), progress=False, inputs=[model]
    )
    assert retrained.attrs["resumed"] == 0, "a unit was resumed from a result of the old model"
    assert retrained.y.tolist() == [2.0 * u["x"] + u["seed"] for u in units]
    with pytest.raises(Exception, match="missing artifact"):
        run_sweep(
            model_unit,
            units,
            folder,
            client,
            fixed=dict(model=str(model)),
            progress=False,
            inputs=[tmp_path / "no_such_model.keras"],
        )


@pytest.mark.slow  # a real Dask cluster
def test_a_sweep_loses_nothing_when_a_worker_is_killed_mid_unit(client, tmp_path):
    client.wait_for_workers(2, timeout=30)
    marker = tmp_path / "killed.pid"
    killed = []

    def kill_when_running():
        deadline = time.monotonic() + 30
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        killed.append(int(marker.read_text()))
        os.kill(killed[0], signal.SIGKILL)

    killer = threading.Thread(target=kill_when_running, daemon=True)
    killer.start()
    table = run_sweep(
        killed_once_unit, GRID, tmp_path / "sweep", client, fixed=dict(marker=str(marker)), progress=False
    )
    killer.join(5)
    assert killed and killed[0] not in client.run(os.getpid).values()  # that worker process is gone
    calm = run_sweep(
        killed_once_unit, GRID, tmp_path / "calm", client, fixed=dict(marker=str(marker)), progress=False
    )  # marker there: nothing waits, nothing is killed
    assert table.error.isna().all()
    pd.testing.assert_frame_equal(results(table), results(calm))
    pd.testing.assert_frame_equal(table[["x", "seed", "y", "draw"]], expected(GRID))


@pytest.mark.slow  # a real Dask cluster
def test_a_raising_unit_is_a_row_with_its_error_and_is_run_again_on_resume(client, tmp_path):
    flag = tmp_path / "fixed"
    table = run_sweep(raising_unit, GRID, tmp_path / "sweep", client, fixed=dict(flag=str(flag)), progress=False)
    bad = table[table.error.notna()]
    assert bad[["x", "seed"]].values.tolist() == [[2, 5], [2, 6]]
    assert all("ZeroDivisionError" in e and "raising_unit" in e for e in bad.error)  # the traceback
    assert bad.y.isna().all() and table.y[table.error.isna()].tolist() == [5, 6, 15, 16]
    assert sweeps.failures(table).error.tolist() == ["ZeroDivisionError: division by zero"] * 2
    with pytest.raises(RuntimeError, match=r"2 units of the sweep raised, e.g. \{'x': 2, 'seed': 5\}: ZeroDivision"):
        sweeps.check_complete(table)
    costs = sweeps.unit_costs(tmp_path / "sweep").sort_values(["x", "seed"], ignore_index=True)
    assert costs[["x", "seed"]].values.tolist() == [[u["x"], u["seed"]] for u in GRID]
    assert costs.failed.tolist() == [False] * 4 + [True] * 2 and (costs.seconds >= 0).all()
    flag.write_text("")
    again = run_sweep(raising_unit, GRID, tmp_path / "sweep", client, fixed=dict(flag=str(flag)), progress=False)
    assert again.error.isna().all() and again.y.tolist() == [5, 6, 15, 16, 25, 26]
    sweeps.check_complete(again)


@pytest.mark.slow  # a real Dask cluster
def test_the_scheduler_parameter_wins_over_the_environment_and_bad_addresses_are_named(client, monkeypatch):
    monkeypatch.setenv(parallel.SCHEDULER_ENV, "tcp://127.0.0.1:9")
    with pytest.raises(
        parallel.SchedulerError,
        match=r"'tcp://127.0.0.1:9' \(named by the environment variable "
        r"GAN_RL_SCHEDULER\)",
    ):
        parallel.connect(timeout=1, announce=False)
    with parallel.connect(scheduler=client.scheduler.address, announce=False) as outside:
        assert outside.scheduler.address == client.scheduler.address
        assert len(outside.scheduler_info()["workers"]) >= 1
    with pytest.raises(parallel.SchedulerError, match=r"'nonsense://x' \(named by the scheduler parameter\)"):
        parallel.connect(scheduler="nonsense://x", timeout=1, announce=False)


@pytest.mark.slow  # papermill and a notebook kernel
def test_a_bad_scheduler_address_in_a_notebook_is_one_line(tmp_path):
    """Notebook 08 connects in a cell: papermill and JupyterLab show the SchedulerError's line, not Dask's source."""
    import nbformat
    import papermill

    from helpers.run.execute import ensure_kernel

    path = tmp_path / "connect.ipynb"
    nbformat.write(
        nbformat.v4.new_notebook(
            cells=[
                nbformat.v4.new_code_cell(
                    "from helpers.parallel import connect\nconnect(scheduler='nonsense://x', timeout=1, announce=False)"
                )
            ]
        ),
        str(path),
    )
    with pytest.raises(papermill.PapermillExecutionError) as err:
        papermill.execute_notebook(
            str(path),
            str(tmp_path / "out.ipynb"),
            kernel_name=ensure_kernel(),
            cwd=str(ROOT),
            progress_bar=False,
            log_output=False,
        )
    assert (
        err.value.ename == "SchedulerError" and "'nonsense://x' (named by the scheduler parameter)" in err.value.evalue
    )
    failed = nbformat.read(str(tmp_path / "out.ipynb"), as_version=4)
    errors = [o for c in failed.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert len(errors) == 1 and len(errors[0]["traceback"]) == 1, errors[0]["traceback"]


# ----------------------------------------------------------------------------- notebook 08's views


def a2c_table(shift):
    """A sweep table of two settings x two seeds x three maps: every arm solves ``shift[arm]`` more
    than standard on every map (standard's rates vary by map)."""
    rows = []
    for setting in ("dissertation", "plain_sgd_sampled"):
        for k in (1, 2):
            for m, base in enumerate((0.2, 0.5, 0.3)):
                for arm in ("gan", "standard", "random"):
                    rows.append(
                        dict(
                            setting=setting,
                            seed=k,
                            map=m,
                            map_seed=100 * k + m,
                            arm=arm,
                            runs=10,
                            solved=base + shift.get(arm, 0.0),
                            episodes=500.0,
                            diverged=0,
                            env_steps=1,
                        )
                    )
    return pd.DataFrame(rows)


def test_a2c_effects_are_per_map_differences_per_seed_and_pooled_over_seeds():
    from helpers.experiments import seed_sweeps as ss

    effects = ss.a2c_effects(a2c_table({"gan": -0.1, "random": 0.0}), n_boot=200)
    assert len(effects) == 2 * 2 * 2 + 2 * 2  # (setting, seed, arm) rows, then (setting, arm) pooled
    gan = effects[effects.arm == "gan"]
    np.testing.assert_allclose(gan.estimate, -0.1)
    np.testing.assert_allclose(gan[["low", "high"]], -0.1)  # the same difference on every map
    assert gan.maps.tolist() == [3, 3, 3, 3, 6, 6] and (gan["baseline higher"] == gan.maps).all()
    random = effects[effects.arm == "random"]
    assert (random.estimate == 0).all() and (random.p == 1).all() and (random.verdict == "identical").all()
    rates = ss.a2c_rates(a2c_table({}), n_boot=200)
    np.testing.assert_allclose(rates["solved rate"], (0.2 + 0.5 + 0.3) / 3)
    assert (rates["low"] < rates["solved rate"]).all() and (rates["runs"] == 30).all()


def test_unit_costs_of_an_empty_folder_say_to_run_the_sweep(tmp_path):
    with pytest.raises(FileNotFoundError, match="holds no unit results: run the sweep first"):
        sweeps.unit_costs(tmp_path / "nothing")


def test_a2c_across_seeds_counts_the_seeds_on_each_side_of_zero():
    from helpers.experiments import seed_sweeps as ss

    table = a2c_table({"gan": -0.1, "random": 0.0})
    rows = ss.a2c_across_seeds(ss.a2c_effects(table, n_boot=200)).set_index(["setting", "arm"])
    assert len(rows) == 4 and rows.loc[("dissertation", "gan"), "estimate"] == pytest.approx(-0.1)
    assert rows.loc[("dissertation", "gan"), ["seeds below 0", "seeds"]].tolist() == [2, 2]
    assert rows.loc[("dissertation", "random"), ["seeds below 0", "seeds"]].tolist() == [0, 2]
    assert rows.loc[("dissertation", "gan"), "baseline mean"] == pytest.approx((0.2 + 0.5 + 0.3) / 3)
    assert rows.loc[("dissertation", "gan"), "arm mean"] == pytest.approx((0.2 + 0.5 + 0.3) / 3 - 0.1)
    # three maps per seed: the exact sign-flip p of each seed is 2/8 at best, so no seed's verdict is "lower"
    assert rows.loc[("dissertation", "gan"), ["seeds lower", "seeds higher"]].tolist() == [0, 0]


def test_reward_across_seeds_counts_each_experiment_seeds_own_units():
    from helpers.experiments import seed_sweeps as ss

    effects = pd.DataFrame(
        {
            "variant": ["v"] * 5,
            "experiment_seed": [1, 1, 2, 2, 2],
            "outcome": ["won fraction"] * 4 + ["other"],
            "low": [-0.3, -0.2, 0.1, -0.1, 0.5],
            "high": [-0.1, 0.1, 0.2, 0.1, 0.6],
        }
    )
    pooled = pd.DataFrame(
        {
            "variant": ["v"] * 4,
            "experiment_seed": [1, 2, "all", "all"],
            "GAN seeds": [2] * 4,
            "outcome": ["won fraction"] * 3 + ["other"],
            "maps": [5, 5, 10, 10],
            "estimate": [-0.1, 0.05, -0.025, 0.55],
            "low": [-0.2, 0.0, -0.1, 0.5],
            "high": [0.0, 0.1, 0.05, 0.6],
        }
    )
    rows = ss.reward_across_seeds(effects, pooled).set_index("experiment_seed")
    assert rows["units"].tolist() == [2, 2, 4]  # the other outcome's rows are not counted
    assert rows["unit CI below 0"].tolist() == [1, 0, 1] and rows["unit CI above 0"].tolist() == [0, 1, 1]
    assert rows.loc["all", ["GAN seeds", "maps"]].tolist() == [2, 10]
    assert rows.loc[2, ["low", "high"]].tolist() == [0.0, 0.1]


def test_the_code_version_hashes_every_subpackage_recursively(tmp_path):
    import shutil

    copy = tmp_path / "helpers"
    shutil.copytree(ROOT / "helpers", copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert sweeps.code_version(copy) == sweeps.code_version()
    deep = sorted(p for p in copy.rglob("*.py") if len(p.relative_to(copy).parts) >= 3)
    assert deep, "helpers/ has modules two levels down (e.g. learners/a2c/kernel.py)"
    for path in (deep[0], copy / "env" / "maps.py"):
        before = sweeps.code_version(copy)
        path.write_text(path.read_text() + "\n# a change\n")
        assert sweeps.code_version(copy) != before, f"a change to {path.relative_to(copy)} must make new unit keys"
    moved = copy / "env" / "maps.py"
    before = sweeps.code_version(copy)
    moved.rename(copy / "env" / "maps_moved.py")
    assert sweeps.code_version(copy) != before, "a renamed module must make new unit keys"
