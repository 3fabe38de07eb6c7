"""The pipeline in a real subprocess, on a small stand-in notebook, stopped by real signals.

The stand-in stage starts two worker processes that ignore SIGINT (as a worker busy in
compiled code would), writes the kernel's and the workers' pids, then sleeps in a long cell.
"""

import json
import os
import signal
import subprocess
import sys
import time

import nbformat
import psutil
import pytest
from nbformat.v4 import new_code_cell, new_notebook

from helpers.paths import ROOT

pytestmark = pytest.mark.slow  # every test runs the pipeline in a subprocess

STAGE = "01_standin.ipynb"

WORKER_MODULE = """
import signal
import time


def stubborn(seconds):
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    time.sleep(seconds)
"""

DRIVER = """
import os
import sys
from pathlib import Path

from helpers.run import pipeline

tmp = Path(sys.argv[1])
dirs = {k: str(tmp / k) for k in ("data_dir", "results_dir", "notebook_dir", "running_dir", "failed_dir")}
dirs.update(input_dir=dirs["data_dir"], readme=str(tmp / "README.md"))
registry = {"01_standin.ipynb": {"quick": {}}}
sys.exit(pipeline.main(sys.argv[2:], notebook_dir=tmp / "notebooks", registry=registry, dirs=dirs,
                       grace=float(os.environ["GRACE"]), heartbeat=2))
"""


def make_notebook(tmp, kernel_ignores_sigint=False):
    params = new_code_cell(
        'results_dir = "results"\nmode = "sleep"  # sleep | fail | ok', metadata={"tags": ["parameters"]}
    )
    setup = new_code_cell(
        "import os, signal, time, multiprocessing\nfrom pathlib import Path\nfrom stubborn import stubborn\n"
        'if mode == "fail":\n    raise ValueError("deliberate failure")\n'
        + ("signal.signal(signal.SIGINT, signal.SIG_IGN)\n" if kernel_ignores_sigint else "")
        + 'workers = []\nif mode == "sleep":\n'
        '    workers = [multiprocessing.get_context("spawn").Process(target=stubborn, args=(300,)) for _ in range(2)]\n'
        "    for w in workers:\n        w.start()\n"
        "Path(results_dir).mkdir(parents=True, exist_ok=True)\n"
        '(Path(results_dir) / "pids.json").write_text(str([os.getpid()] + [w.pid for w in workers]))\n'
        'print("workers started", flush=True)'
    )
    long_cell = new_code_cell('time.sleep(300 if mode == "sleep" else 0)')
    last = new_code_cell('print("finished")')
    nb = new_notebook(
        cells=[params, setup, long_cell, last],
        metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
    )
    (tmp / "notebooks").mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, str(tmp / "notebooks" / STAGE))
    (tmp / "notebooks" / "stubborn.py").write_text(WORKER_MODULE)
    (tmp / "driver.py").write_text(DRIVER)
    previous = tmp / "notebook_dir" / STAGE  # an earlier successful run's notebook, which must survive
    previous.parent.mkdir(parents=True, exist_ok=True)
    previous.write_text("previous executed notebook\n")
    return previous


def start(tmp, *args, grace=5):
    return subprocess.Popen(
        [sys.executable, str(tmp / "driver.py"), str(tmp), "--profile", "scratch", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "GRACE": str(grace)},
    )


def wait_for_pids(tmp, proc, timeout=90):
    path = tmp / "results_dir" / "pids.json"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().strip():
            time.sleep(1.0)  # into the long cell
            return json.loads(path.read_text())
        if proc.poll() is not None:
            pytest.fail(f"pipeline ended early: {proc.communicate()}")
        time.sleep(0.2)
    proc.kill()
    pytest.fail("the stand-in stage never started its workers")


def gone(pid, timeout=10):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.2)
    return False


def check_failed_stage(tmp, previous, expect):
    failed = tmp / "failed_dir" / "01_standin.FAILED.ipynb"
    assert failed.exists(), "the partial notebook is kept under a failed path"
    nb = nbformat.read(str(failed), as_version=4)
    assert nb.metadata["pipeline"]["status"] == "failed"
    assert expect in (tmp / "failed_dir" / "01_standin.FAILED.txt").read_text()
    assert previous.read_text() == "previous executed notebook\n", "the earlier executed notebook is untouched"
    assert not any((tmp / "running_dir").iterdir()), "nothing is left in the running folder"


@pytest.mark.parametrize("sig, beat", [(signal.SIGTERM, False), (signal.SIGINT, True)])
def test_signal_ends_the_stage_and_every_worker(tmp_path, sig, beat):
    previous = make_notebook(tmp_path)
    proc = start(tmp_path)
    pids = wait_for_pids(tmp_path, proc)
    assert len(pids) == 3 and all(psutil.pid_exists(p) for p in pids)
    if beat:  # the heartbeat does not depend on the signal: waited for under one of them
        time.sleep(5.0)  # long enough for a heartbeat line (they come every 2 s), with margin for a loaded machine
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (out, err)
    assert f"stage 01_standin.ipynb interrupted by {sig.name} in cell 4" in err and "time.sleep" in err, err
    assert "running for" in out or not beat, "a silent long cell gets heartbeat lines"
    left = [p for p in pids if not gone(p)]
    assert not left, f"processes left running: {left}"
    check_failed_stage(tmp_path, previous, "KeyboardInterrupt")


def test_kernel_that_ignores_the_interrupt_is_ended_after_the_grace_period(tmp_path):
    previous = make_notebook(tmp_path, kernel_ignores_sigint=True)
    proc = start(tmp_path, grace=3)
    pids = wait_for_pids(tmp_path, proc)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, (out, err)
    assert "interrupted by SIGTERM" in err, err
    left = [p for p in pids if not gone(p)]
    assert not left, f"processes left running: {left}"
    check_failed_stage(tmp_path, previous, "interrupted by SIGTERM")


def test_failing_cell_is_named_nothing_looks_finished_and_a_later_success_removes_the_record(tmp_path):
    previous = make_notebook(tmp_path)
    proc = start(tmp_path, "-p", "mode", "fail")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, (out, err)
    assert "stage 01_standin.ipynb failed in cell 3 (In [3]): import os, signal, time, multiprocessing" in err, err
    assert "\n  ValueError: deliberate failure\n" in err, err
    assert "untouched" in err
    check_failed_stage(tmp_path, previous, "deliberate failure")
    records = sorted(p.name for p in (tmp_path / "failed_dir").iterdir())
    assert records == ["01_standin.FAILED.ipynb", "01_standin.FAILED.txt"], records
    ok = start(tmp_path, "-p", "mode", "ok")  # the same stage again, finishing this time
    out, err = ok.communicate(timeout=120)
    assert ok.returncode == 0, (out, err)
    assert list((tmp_path / "failed_dir").iterdir()) == [], "a failure record outlived the stage's success"


def test_finished_stage_replaces_the_executed_notebook(tmp_path):
    previous = make_notebook(tmp_path)
    reshaped = tmp_path / "results_dir" / "reshaped"  # ledgers of tables renamed after an earlier run
    reshaped.mkdir(parents=True)
    for stage in ("01", "02"):
        (reshaped / f"{stage}.json").write_text("{}\n")
    proc = start(tmp_path, "-p", "mode", "ok")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, (out, err)
    assert "without encryption" not in err  # the kernel talks over local IPC sockets, not TCP
    nb = nbformat.read(str(previous), as_version=4)
    assert [o["text"] for o in nb.cells[-1].outputs] == ["finished\n"]
    assert oct(os.stat(previous).st_mode & 0o777) == oct(0o666 & ~current_umask())
    assert not (tmp_path / "failed_dir").exists()
    assert sorted(p.name for p in reshaped.iterdir()) == ["02.json"]  # this stage wrote its tables anew


def current_umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


DASK_STAGE = """
import os, time
from pathlib import Path
from helpers.parallel import connect, map_units


def busy(seconds):   # a unit that computes (as a learner does), not one that waits
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


Path(results_dir).mkdir(parents=True, exist_ok=True)
with connect(n_workers=2) as client:   # GAN_RL_SCHEDULER, when set, names an outside scheduler
    (Path(results_dir) / "pids.json").write_text(str([os.getpid()]))
    done = [i for i, _ in map_units(busy, [10 if mode == "sleep" else 0.1] * 4, client)]
    print(f"{len(done)} units done")
"""


def make_dask_notebook(tmp):
    params = new_code_cell('results_dir = "results"\nmode = "sleep"  # sleep | ok', metadata={"tags": ["parameters"]})
    nb = new_notebook(
        cells=[params, new_code_cell(DASK_STAGE)],
        metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}},
    )
    (tmp / "notebooks").mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, str(tmp / "notebooks" / STAGE))
    (tmp / "driver.py").write_text(DRIVER)


def test_interrupting_a_stage_whose_dask_workers_are_busy_prints_only_the_pipeline_s_lines(tmp_path):
    make_dask_notebook(tmp_path)
    proc = start(tmp_path, grace=20)  # the pipeline's own grace: time for the cell to close its cluster
    wait_for_pids(tmp_path, proc)
    time.sleep(3.0)  # the units are running in the workers
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 128 + signal.SIGINT, (out, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines[0] == "pipeline: got SIGINT; interrupting the running cell", err
    assert "interrupted by SIGINT in cell 3" in lines[1], err
    assert len(lines) == 3 and "Traceback" not in err and "distributed" not in err, err


def test_a_stage_on_an_outside_scheduler_ends_without_kernel_noise(tmp_path):
    from dask.distributed import LocalCluster

    make_dask_notebook(tmp_path)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        proc = subprocess.Popen(
            [sys.executable, str(tmp_path / "driver.py"), str(tmp_path), "--profile", "scratch", "-p", "mode", "ok"],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "GRACE": "5", "GAN_RL_SCHEDULER": cluster.scheduler_address},
        )
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, (out, err)
    assert "4 units done" in out and f"on scheduler {cluster.scheduler_address}" in out, out
    assert err.strip() == "" and "KeyboardInterrupt" not in out, (out, err)


def test_the_kernel_s_stderr_passes_through_but_for_ipykernel_s_exit_race_message():
    import io

    from helpers.run.execute import kernel_stderr

    race = (
        "Task was destroyed but it is pending!\n"
        "task: <Task pending name='Task-7' coro=<Kernel.dispatch_control() running at kernelbase.py:372>>\n"
    )
    other = "Task was destroyed but it is pending!\ntask: <Task pending name='Task-8' coro=<my_job() running>>\n"
    sink = io.StringIO()
    kernel_stderr(io.BytesIO(("warning: a\n" + race + other + "Traceback (most recent call last):\n").encode()), sink)
    assert sink.getvalue() == "warning: a\n" + other + "Traceback (most recent call last):\n"
