"""Run the notebooks in order with papermill, under a named profile.

    python -m helpers.pipeline --profile paper   # the dissertation's scale -> data/, results/
    python -m helpers.pipeline --profile quick   # small, for the tests -> build/quick/

Each notebook's parameters cell takes ``data_dir`` and ``results_dir`` (relative to the
repository root), so the quick profile never touches the committed paper-scale artifacts.
"""
import argparse
import json
import os
import sys
import time

from helpers.artifacts import atomic_path
from helpers.paths import ROOT, repo_path

KERNEL_NAME = "gan-rl-venv"

# notebook -> {profile: parameters}; data_dir/results_dir are added per profile
NOTEBOOKS = {
    "01_data_collection.ipynb": {
        "paper": dict(tasks_per_edge=200, seed=2018),
        "quick": dict(tasks_per_edge=6, seed=2018),
    },
    "02_reward_gan.ipynb": {
        "paper": dict(seed=2018, iterations=5000, n_samples=1000),
        "quick": dict(seed=2018, iterations=300, n_samples=1000),
    },
    "03_policy_gan.ipynb": {
        "paper": dict(seed=2018, iterations=10000, n_samples=1000),
        "quick": dict(seed=2018, iterations=300, n_samples=1000),
    },
    "04_reward_warm_start.ipynb": {
        "paper": dict(seed=2018, n_repeats=100, n_episodes=2000, n_boot=10000),
        "quick": dict(seed=2018, n_repeats=6, n_episodes=300, n_boot=500),
    },
    "05_a2c_warm_start.ipynb": {
        "paper": dict(seed=2018, n_maps=100, runs_per_arm=10, n_episodes=1000, warm_start=200, n_boot=2000,
                      check_maps=20, check_episodes=300),
        "quick": dict(seed=2018, n_maps=4, runs_per_arm=2, n_episodes=40, warm_start=15, n_boot=200,
                      check_maps=4, check_episodes=20),
    },
}

PROFILE_DIRS = {
    "paper": dict(data_dir="data", results_dir="results", notebook_dir="results", readme="README.md"),
    "quick": dict(data_dir="build/quick/data", results_dir="build/quick/results",
                  notebook_dir="build/quick/notebooks", readme="build/quick/README_results.md"),
}


def ensure_kernel():
    """Install (inside this interpreter's prefix) a kernelspec that runs *this* Python.

    Papermill and nbval then never depend on whichever "python3" kernel a user has.
    """
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        spec = KernelSpecManager().get_kernel_spec(KERNEL_NAME)
        if os.path.realpath(spec.argv[0]) == os.path.realpath(sys.executable):
            return KERNEL_NAME
    except NoSuchKernel:
        pass
    from ipykernel.kernelspec import install

    install(kernel_name=KERNEL_NAME, display_name="Python (gan-rl venv)", prefix=sys.prefix)
    return KERNEL_NAME


def parameters(notebook, profile):
    dirs = PROFILE_DIRS[profile]
    return dict(NOTEBOOKS[notebook][profile], data_dir=dirs["data_dir"], results_dir=dirs["results_dir"])


def run(profile, only=None):
    """Execute every notebook (or those named in ``only``) and return their wall times in seconds."""
    import papermill

    kernel = ensure_kernel()
    out_dir = repo_path(PROFILE_DIRS[profile]["notebook_dir"])
    out_dir.mkdir(parents=True, exist_ok=True)
    timings = {}
    for notebook in NOTEBOOKS:
        if only and notebook not in only:
            continue
        start = time.perf_counter()
        print(f"[{profile}] {notebook}", flush=True)
        papermill.execute_notebook(
            str(ROOT / "notebooks" / notebook), str(out_dir / notebook),
            parameters=parameters(notebook, profile), kernel_name=kernel,
            cwd=str(ROOT / "notebooks"), progress_bar=False,
        )
        timings[notebook] = round(time.perf_counter() - start, 1)
        print(f"[{profile}] {notebook} done in {timings[notebook]} s", flush=True)
    timing_file = repo_path(PROFILE_DIRS[profile]["results_dir"]) / "pipeline_timings.json"
    previous = json.loads(timing_file.read_text()) if timing_file.exists() else {}
    with atomic_path(timing_file) as tmp:
        tmp.write_text(json.dumps({**previous, **timings}, indent=1) + "\n")
    from helpers import report

    print("wrote", report.write(PROFILE_DIRS[profile]["readme"], PROFILE_DIRS[profile]["results_dir"]))
    return timings


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", choices=sorted(PROFILE_DIRS), default="paper")
    parser.add_argument("--only", nargs="*", help="notebook file names to run (default: all)")
    args = parser.parse_args(argv)
    run(args.profile, args.only)


if __name__ == "__main__":
    main()
