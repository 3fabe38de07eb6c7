"""Run the notebooks in order with papermill, under a named profile.

    python -m helpers.run.pipeline --profile paper                 # make reproduce: data/, results/
    python -m helpers.run.pipeline --profile quick                 # make test: small, in build/quick/
    python -m helpers.run.pipeline --profile scratch -p seed 7     # a rerun with changed parameters, build/scratch/
    python -m helpers.run.pipeline --profile paper --only 02_reward_gan   # one stage ("02" is enough)
    python -m helpers.run.pipeline --profile paper --resume        # make reproduce: an interrupted run goes on
    python -m helpers.run.pipeline --list                          # the stages and their parameters

One source for every parameter: each notebook's parameters cell holds the dissertation's
values. The paper profile injects only where outputs go (``data_dir``, ``results_dir``); the
quick profile injects only what makes a run small (and its own folders); ``-p NAME VALUE``
changes a parameter (not allowed under paper, whose outputs are the committed ones).
Every value is checked (``helpers.run.params``) before anything runs, and so is every input a stage
reads from an earlier stage (``helpers.artifacts.INPUTS``): it must be there and whole, and under quick,
when that earlier stage is not part of this run, its executed notebook must record writing that very
file with the stage's current code cells and parameters (:func:`check_upstream`; ``--from`` reruns it).

Nothing that failed looks finished: a stage's executed notebook is written under
``build/running/`` and renamed into place only when every cell ran. A failed or interrupted
stage keeps its partial notebook as ``build/failed/<profile>/<stage>.FAILED.ipynb`` (with
papermill's error, also in ``.FAILED.txt`` beside it), leaves the previous executed notebook
untouched, and the pipeline exits non-zero naming the stage and the cell. SIGINT and SIGTERM
interrupt the running cell, then end the kernel and every process it started.

Adding a notebook: put ``notebooks/NN_name.ipynb`` (first cell tagged ``parameters``, holding
``data_dir``/``results_dir``/``input_dir`` as needed), add ``"NN_name.ipynb": {"quick": {...}}``
to :data:`NOTEBOOKS` (stages run in the order of this dict), add its parameter rules to
``helpers.run.params.RULES`` and its artifacts to ``helpers.artifacts.PRODUCERS``.
"""

import argparse
import ast
import difflib
import json
import os
import signal
import sys

from helpers.artifacts import INPUTS, ArtifactError, atomic_path, check_inputs, fingerprints, producer_of
from helpers.paths import PROFILE_DIRS, relative, repo_path
from helpers.run.execute import (
    GRACE_SECONDS,
    HEARTBEAT_SECONDS,
    KERNEL_NAME,
    StageFailed,
    Stopper,
    ensure_kernel,
    run_stage,
)
from helpers.run.provenance import commit, same_code
from helpers.run.stages import NOTEBOOK_DIR, NOTEBOOKS, PipelineError, changed_code_cells, parameters_cell

OUTPUT_PARAMETERS = ("data_dir", "results_dir")  # all the paper profile may inject
LOCATION_PARAMETERS = ("input_dir",) + OUTPUT_PARAMETERS  # what the other profiles inject as folders
# profiles whose partial runs refuse an upstream artifact that its stage's last run there does not vouch for
# (check_upstream): not paper, whose committed data/ is older than some notebooks by design (the README says
# which), nor scratch, whose stages each run with the -p values of the user's choosing
CHECKED_UPSTREAM = ("quick",)


# ----------------------------------------------------------------------------- parameters


def parameters(notebook, profile, overrides=None, notebook_dir=None, registry=None, dirs=None):
    """The parameters the pipeline injects into ``notebook`` under ``profile``.

    paper: only the output folders the notebook has; other profiles: their folders, the
    registry's parameters for that profile and ``overrides`` (only those the notebook has).
    """
    registry = NOTEBOOKS if registry is None else registry
    dirs = PROFILE_DIRS[profile] if dirs is None else dirs
    names = parameters_cell((NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / notebook)
    keys = OUTPUT_PARAMETERS if profile == "paper" else LOCATION_PARAMETERS
    injected = {k: dirs[k] for k in keys if k in names}
    injected.update(registry[notebook].get(profile, {}))
    injected.update({k: v for k, v in (overrides or {}).items() if k in names})
    return injected


def resolved_parameters(notebook, profile, overrides=None, notebook_dir=None, registry=None, dirs=None):
    """Every parameter of ``notebook`` as it will run: its own values, then what is injected."""
    own = parameters_cell((NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / notebook)
    return {**own, **parameters(notebook, profile, overrides, notebook_dir, registry, dirs)}


def select(only, registry=None):
    """The stages named in ``only`` (None: all), in pipeline order; names may omit ".ipynb" or be
    just the number ("02"). Unknown or empty selections raise a PipelineError listing the names."""
    registry = NOTEBOOKS if registry is None else registry
    valid = list(registry)
    listing = "valid names: " + ", ".join(valid)
    if only is None:
        return valid
    if not only:
        raise PipelineError(f"--only needs at least one notebook name; {listing}")
    chosen = []
    for name in only:
        matches = [nb for nb in valid if name in (nb, nb.removesuffix(".ipynb"), nb.split("_", 1)[0])]
        if len(matches) != 1:
            close = difflib.get_close_matches(name, valid + [nb.removesuffix(".ipynb") for nb in valid], n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise PipelineError(f"--only: no notebook {name!r}{hint}; {listing}")
        chosen.append(matches[0])
    return [nb for nb in valid if nb in chosen]


def downstream(start, registry=None):
    """``start`` (a name as :func:`select` takes it) and every stage that reads, directly or through
    another stage, an artifact it writes (``helpers.artifacts.INPUTS``), in pipeline order."""
    try:
        chosen = set(select([start], registry))
    except PipelineError as err:
        raise PipelineError(str(err).replace("--only:", "--from:", 1)) from None
    for notebook in select(None, registry):
        if any(producer_of(name) in chosen for name in INPUTS.get(notebook, ())):
            chosen.add(notebook)
    return [nb for nb in select(None, registry) if nb in chosen]


def check_upstream(notebook, values, profile, skip=(), notebook_dir=None, registry=None, dirs=None):
    """A one-line ArtifactError if an input of ``notebook`` (parameters ``values``) made by a stage not in
    ``skip`` is not what that stage's executed notebook in ``dirs["notebook_dir"]`` records writing: that run
    must have had the stage's current code cells and the parameters ``profile`` gives it now, and the sha256 it
    recorded of the file must be the file's."""
    for path, sha in fingerprints(notebook, values, "inputs").items():
        producer = producer_of(path)
        why = None if producer in skip else _unrecorded(producer, path, sha, profile, notebook_dir, registry, dirs)
        if why:
            number = producer.split("_", 1)[0]
            raise ArtifactError(
                f"stale artifact {path}: {why}; rerun that stage first: .venv/bin/python -m "
                f"helpers.run.pipeline --profile {profile} --from {number} "
                f"(or make refresh-references STAGE={number})"
            )


def _unrecorded(producer, path, sha, profile, notebook_dir, registry, dirs):
    """Why the last run of ``producer`` under ``profile`` does not vouch for ``path`` (sha256 ``sha``), or None."""
    source = (NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / producer
    executed = repo_path((PROFILE_DIRS[profile] if dirs is None else dirs)["notebook_dir"]) / producer
    if not executed.exists():
        return f"no executed {relative(executed)} records making it"
    changed, total = changed_code_cells(executed, source)
    if changed:
        return f"made by an earlier version of {relative(source)} ({changed} of its {total} code cells differ)"
    metadata = json.loads(executed.read_text())["metadata"]
    if metadata.get("papermill", {}).get("parameters") != parameters(
        producer, profile, None, notebook_dir, registry, dirs
    ):
        return f"made by {relative(source)} with other parameters than --profile {profile} gives it now"
    if metadata.get("pipeline", {}).get("outputs", {}).get(path) != sha:
        return f"not the file {relative(executed)} records writing"
    return None


def already_run(notebook, injected, notebook_dir=None, dirs=None):
    """Why ``notebook`` need not run again under ``dirs`` (its executed copy records a completed run of this very
    code, with nothing uncommitted, the parameters ``injected`` and its inputs and outputs as the files are now),
    or None: ``--resume`` continues an interrupted run of one code without redoing its finished stages, also
    after the finished stages' record has been committed."""
    executed = repo_path(dirs["notebook_dir"]) / notebook
    if not executed.exists():
        return None
    metadata = json.loads(executed.read_text())["metadata"]
    record = metadata.get("pipeline", {})
    sha, uncommitted = commit()
    if sha is None or uncommitted or record.get("status") != "completed" or not same_code(record.get("commit"), sha):
        return None
    if record.get("uncommitted") or metadata.get("papermill", {}).get("parameters") != injected:
        return None
    values = {**parameters_cell((NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / notebook), **injected}
    if any(fingerprints(notebook, values, which) != record.get(which) for which in ("inputs", "outputs")):
        return None
    return f"its executed copy records a completed run of this code ({record['commit'][:7]}) on these files"


def parse_value(text):
    """A -p value: a Python literal (3, 0.5, True, None, [1, 2], "x") or else the plain string."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def plan(profile, only=None, overrides=None, notebook_dir=None, registry=None, dirs=None):
    """[(notebook, injected parameters)] to run, every value checked first (PipelineError if not)."""
    from helpers.run import params

    registry = NOTEBOOKS if registry is None else registry
    notebook_dir = NOTEBOOK_DIR if notebook_dir is None else notebook_dir
    overrides = overrides or {}
    stages = select(only, registry)
    if overrides and profile == "paper":
        raise PipelineError(
            "-p is not allowed with --profile paper: its outputs are the committed data/ and "
            "results/, made from the notebooks' own values; edit the parameters cell, or use "
            "--profile scratch (writes build/scratch/)"
        )
    if overrides and profile == "quick":
        raise PipelineError(
            "-p is not allowed with --profile quick: make test and nbval compare its outputs with "
            "the committed references; use --profile scratch (writes build/scratch/)"
        )
    known = {nb: parameters_cell(notebook_dir / nb) for nb in stages}
    for name in overrides:
        if not any(name in names for names in known.values()):
            offered = sorted(set().union(*known.values()))
            raise PipelineError(
                f"-p {name}: no selected notebook has a parameter {name!r}; their parameters are {', '.join(offered)}"
            )
    out = []
    for k, nb in enumerate(stages):
        injected = parameters(nb, profile, overrides, notebook_dir, registry, dirs)
        values = {**known[nb], **injected}
        try:
            if nb in params.RULES:
                params.check(nb, values)
            if "input_dir" in values:  # inputs made by an earlier stage of this run are not there yet
                check_inputs(nb, values["input_dir"], skip=stages[:k], values=values)
                if profile in CHECKED_UPSTREAM:
                    check_upstream(nb, values, profile, stages[:k], notebook_dir, registry, dirs)
        except (params.ParameterError, ArtifactError) as err:
            raise PipelineError(f"{err}" if isinstance(err, params.ParameterError) else f"{nb}: {err}") from None
        out.append((nb, injected))
    return out


# ----------------------------------------------------------------------------- the run


def write_timings(profile, timings, dirs=None):
    dirs = PROFILE_DIRS[profile] if dirs is None else dirs
    timing_file = repo_path(dirs["results_dir"]) / "pipeline_timings.json"
    previous = {}
    if timing_file.exists():
        old = json.loads(timing_file.read_text())
        previous = old.get("seconds", old) if isinstance(old, dict) else {}
    content = {"cpu_count": os.cpu_count(), "seconds": {**previous, **timings}}
    with atomic_path(timing_file) as tmp:
        tmp.write_text(json.dumps(content, indent=1) + "\n")
    return timing_file


def run(
    profile,
    only=None,
    overrides=None,
    notebook_dir=None,
    registry=None,
    dirs=None,
    grace=GRACE_SECONDS,
    heartbeat=HEARTBEAT_SECONDS,
    resume=False,
):
    """Execute the selected notebooks in order; returns their wall times in seconds. ``resume``: skip the
    stages :func:`already_run` vouches for.

    Raises PipelineError (bad input, before anything runs) or StageFailed."""
    stages = plan(profile, only, overrides, notebook_dir, registry, dirs)
    dirs = PROFILE_DIRS[profile] if dirs is None else dirs
    kernel = ensure_kernel()
    repo_path(dirs["notebook_dir"]).mkdir(parents=True, exist_ok=True)
    timings = {}
    with Stopper(grace) as stopper:
        for notebook, injected in stages:
            if stopper.signum:
                raise StageFailed(
                    f"stopped by {signal.Signals(stopper.signum).name} before stage {notebook}",
                    exit_code=stopper.exit_code,
                )
            done = already_run(notebook, injected, notebook_dir, dirs) if resume else None
            if done:
                print(f"[{profile}] {notebook} not run again: {done}", flush=True)
                continue
            shown = ", ".join(f"{k}={v!r}" for k, v in injected.items())
            print(f"[{profile}] {notebook} ({shown})", flush=True)
            seconds = run_stage(notebook, profile, injected, kernel, stopper, notebook_dir, dirs, heartbeat)
            timings[notebook] = round(seconds, 1)
            print(f"[{profile}] {notebook} done in {timings[notebook]} s", flush=True)
            write_timings(profile, {notebook: timings[notebook]}, dirs)  # kept if a later stage fails
        if stopper.signum:
            raise StageFailed(
                f"stopped by {signal.Signals(stopper.signum).name} after the last stage", exit_code=stopper.exit_code
            )
    return timings


def describe_stages(registry=None, notebook_dir=None):
    registry = NOTEBOOKS if registry is None else registry
    lines = []
    for nb in registry:
        values = parameters_cell((NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / nb)
        quick = registry[nb].get("quick", {})
        lines.append(
            f"{nb}\n  parameters: "
            + ", ".join(f"{k}={v!r}" for k, v in values.items())
            + ("\n  quick profile: " + ", ".join(f"{k}={v!r}" for k, v in quick.items()) if quick else "")
        )
    return "\n".join(lines)


def main(argv=None, notebook_dir=None, registry=None, dirs=None, grace=GRACE_SECONDS, heartbeat=HEARTBEAT_SECONDS):
    parser = argparse.ArgumentParser(
        prog="python -m helpers.run.pipeline", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--profile", choices=sorted(PROFILE_DIRS), default="paper")
    parser.add_argument(
        "--only", nargs="*", metavar="NOTEBOOK", help="notebooks to run, e.g. 02_reward_gan (default: all, in order)"
    )
    parser.add_argument(
        "-p",
        "--parameter",
        nargs=2,
        action="append",
        metavar=("NAME", "VALUE"),
        default=[],
        help="set a notebook parameter (not with --profile paper); VALUE is a Python literal",
    )
    parser.add_argument(
        "--from",
        dest="start",
        metavar="NOTEBOOK",
        help="run this notebook and every stage that reads what it writes, in order",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="skip a stage whose executed copy records a completed run at this commit on the files as they are",
    )
    parser.add_argument("--list", action="store_true", help="list the stages and their parameters, then stop")
    parser.add_argument("--names", action="store_true", help="print the selected stages' names, then stop")
    parser.add_argument(
        "--register-kernel",
        action="store_true",
        help=f"register the {KERNEL_NAME!r} kernel in this environment, then stop",
    )
    args = parser.parse_args(argv)
    if args.register_kernel:
        print(f"kernel {ensure_kernel()!r} runs {sys.executable}")
        return 0
    if args.list:
        print(describe_stages(registry, notebook_dir))
        return 0
    overrides = {name: parse_value(value) for name, value in args.parameter}
    try:
        only = downstream(args.start, registry) if args.start else args.only
        if args.names:
            print(" ".join(select(only, registry)))
            return 0
        run(
            args.profile,
            only,
            overrides,
            notebook_dir,
            registry,
            dirs,
            grace=grace,
            heartbeat=heartbeat,
            resume=args.resume,
        )
    except PipelineError as err:
        parser.exit(2, f"pipeline: error: {err}\n")
    except StageFailed as err:
        print(f"pipeline: {err}", file=sys.stderr, flush=True)
        return err.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
