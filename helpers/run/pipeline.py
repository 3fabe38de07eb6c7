"""Run the notebooks in order with papermill, under a named profile.

    python -m helpers.run.pipeline --profile paper                 # make reproduce: data/, results/
    python -m helpers.run.pipeline --profile quick                 # make test: small, in build/quick/
    python -m helpers.run.pipeline --profile scratch -p seed 7     # a rerun with changed parameters, build/scratch/
    python -m helpers.run.pipeline --profile paper --only 02_reward_gan   # one stage ("02" is enough)
    python -m helpers.run.pipeline --list                          # the stages and their parameters

One source for every parameter: each notebook's parameters cell holds the dissertation's
values. The paper profile injects only where outputs go (``data_dir``, ``results_dir``); the
quick profile injects only what makes a run small (and its own folders); ``-p NAME VALUE``
changes a parameter (not allowed under paper, whose outputs are the committed ones).
Every value is checked (``helpers.run.params``) before anything runs.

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
import threading
import time

from helpers.artifacts import ArtifactError, atomic_path, check_inputs, fingerprints
from helpers.paths import FAILED_DIR, PROFILE_DIRS, RUNNING_DIR, relative, repo_path
from helpers.run.stages import NOTEBOOK_DIR, NOTEBOOKS, PipelineError, parameters_cell

KERNEL_NAME = "gan-rl-venv"
KERNEL_DISPLAY_NAME = "Python (gan-rl venv)"

OUTPUT_PARAMETERS = ("data_dir", "results_dir")            # all the paper profile may inject
LOCATION_PARAMETERS = ("input_dir",) + OUTPUT_PARAMETERS    # what the other profiles inject as folders
HEARTBEAT_SECONDS = 50   # a running stage prints a line when it has been silent this long
GRACE_SECONDS = 20       # after SIGINT/SIGTERM, how long the running cell gets to stop by itself


class StageFailed(RuntimeError):
    """A stage did not run to the end; the message names the stage and the cell."""

    def __init__(self, message, exit_code=1):
        super().__init__(message)
        self.exit_code = exit_code


# ----------------------------------------------------------------------------- kernel

def ensure_kernel():
    """Install (inside this interpreter's prefix) a kernelspec that runs *this* Python.

    Papermill, nbval and JupyterLab then never depend on whichever "python3" kernel a user has.
    """
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        spec = KernelSpecManager().get_kernel_spec(KERNEL_NAME)
        if os.path.realpath(spec.argv[0]) == os.path.realpath(sys.executable):
            return KERNEL_NAME
    except NoSuchKernel:
        pass
    from ipykernel.kernelspec import install

    install(kernel_name=KERNEL_NAME, display_name=KERNEL_DISPLAY_NAME, prefix=sys.prefix)
    return KERNEL_NAME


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
        raise PipelineError("-p is not allowed with --profile paper: its outputs are the committed data/ and "
                            "results/, made from the notebooks' own values; edit the parameters cell, or use "
                            "--profile scratch (writes build/scratch/)")
    known = {nb: parameters_cell(notebook_dir / nb) for nb in stages}
    for name in overrides:
        if not any(name in names for names in known.values()):
            offered = sorted(set().union(*known.values()))
            raise PipelineError(f"-p {name}: no selected notebook has a parameter {name!r}; "
                                f"their parameters are {', '.join(offered)}")
    out = []
    for k, nb in enumerate(stages):
        injected = parameters(nb, profile, overrides, notebook_dir, registry, dirs)
        values = {**known[nb], **injected}
        try:
            if nb in params.RULES:
                params.check(nb, values)
            if "input_dir" in values:  # inputs made by an earlier stage of this run are not there yet
                check_inputs(nb, values["input_dir"], skip=stages[:k])
        except (params.ParameterError, ArtifactError) as err:
            raise PipelineError(f"{err}" if isinstance(err, params.ParameterError) else f"{nb}: {err}") from None
        out.append((nb, injected))
    return out


# ----------------------------------------------------------------------------- processes

def descendants():
    """Every living process started (directly or not) by this one."""
    import psutil

    try:
        return psutil.Process().children(recursive=True)
    except psutil.Error:
        return []


def end_processes(procs, timeout=3.0):
    """SIGTERM, then SIGKILL after ``timeout`` seconds, to every process of ``procs`` still alive."""
    import psutil

    alive = []
    for p in procs:
        try:
            if p.is_running():
                p.terminate()
                alive.append(p)
        except psutil.Error:
            pass
    _, alive = psutil.wait_procs(alive, timeout=timeout)
    for p in alive:
        try:
            p.kill()
        except psutil.Error:
            pass
    psutil.wait_procs(alive, timeout=timeout)


class Stopper:
    """SIGINT/SIGTERM handling for a run: the first signal interrupts the running cell (SIGINT to
    the kernel's process group, so the kernel's own workers get it too); if the stage has not
    ended after ``grace`` seconds, or on a second signal, the kernel and every process it
    started are ended. Processes are remembered when the signal arrives, so workers whose
    kernel dies are still found."""

    def __init__(self, grace=GRACE_SECONDS):
        self.grace, self.signum, self.known = grace, None, {}
        self.stage_running = threading.Event()
        self._previous = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self.end_all()
        return False

    @property
    def exit_code(self):
        return 128 + self.signum if self.signum else 0

    def remember(self):
        for p in descendants():
            self.known[p.pid] = p

    def _handle(self, signum, frame):
        self.remember()
        if self.signum is not None:  # second signal: no more waiting
            self.end_all()
            return
        self.signum = signum
        print(f"\npipeline: got {signal.Signals(signum).name}; interrupting the running cell", file=sys.stderr,
              flush=True)
        for p in list(self.known.values()):
            try:
                if "ipykernel" in " ".join(p.cmdline()):
                    os.killpg(os.getpgid(p.pid), signal.SIGINT)
            except (OSError, Exception):  # noqa: BLE001 - a process may have ended meanwhile
                pass
        threading.Thread(target=self._watchdog, daemon=True).start()

    def _watchdog(self):
        deadline = time.monotonic() + self.grace
        while self.stage_running.is_set() and time.monotonic() < deadline:
            time.sleep(0.2)
        if self.stage_running.is_set():
            self.end_all()

    def end_all(self):
        """End every process this run started that is still alive."""
        self.remember()
        end_processes(list(self.known.values()))
        self.known = {}


# ----------------------------------------------------------------------------- one stage

class _Output:
    """Passes the kernel's printed output to the terminal and remembers when it last spoke."""

    def __init__(self, stream, clock):
        self.stream, self.clock = stream, clock

    def write(self, text):
        with self.clock.lock:
            self.stream.write(text)
            self.clock.last = time.monotonic()

    def flush(self):
        self.stream.flush()


class _Clock:
    """The running stage: its cell, when it started, when it last printed."""

    def __init__(self, label, n_cells):
        self.label, self.n_cells, self.cell = label, n_cells, None
        self.start = self.last = self.cell_start = time.monotonic()
        self.lock = threading.Lock()
        self.done = threading.Event()

    def started(self, index):
        self.cell, self.cell_start = index, time.monotonic()

    def heartbeat(self, every):
        while not self.done.wait(5.0):
            now = time.monotonic()
            if now - self.last >= every:
                cell = "starting the kernel" if self.cell is None else f"cell {self.cell + 1}/{self.n_cells}"
                with self.lock:
                    print(f"\n{self.label}: {cell} running for {_minutes(now - self.cell_start)} "
                          f"(stage {_minutes(now - self.start)})", flush=True)
                    self.last = now


def _minutes(seconds):
    return f"{int(seconds // 60)} min {int(seconds % 60):02d} s" if seconds >= 60 else f"{seconds:.0f} s"


def _engine(clock, stopper):
    """A papermill engine that reports each cell's start to ``clock`` and stops between cells
    once a signal has arrived."""
    from papermill.engines import NBClientEngine

    class TrackingEngine(NBClientEngine):
        @classmethod
        def execute_managed_notebook(cls, nb_man, kernel_name, **kwargs):
            original = nb_man.cell_start

            def cell_start(cell, cell_index=None, **kw):
                if stopper.signum is not None:
                    raise KeyboardInterrupt(f"stopped by {signal.Signals(stopper.signum).name} before this cell")
                clock.started(cell_index)
                stopper.remember()
                return original(cell, cell_index, **kw)

            nb_man.cell_start = cell_start
            return super().execute_managed_notebook(nb_man, kernel_name, **kwargs)

    return TrackingEngine


def unfinished_cells(nb):
    """Indices of non-empty code cells that did not complete (never ran, or failed)."""
    out = []
    for i, cell in enumerate(nb.cells):
        if cell.cell_type != "code" or not cell.source.strip():
            continue
        status = cell.metadata.get("papermill", {}).get("status")
        errors = [o for o in cell.get("outputs", []) if o.get("output_type") == "error"]
        if cell.get("execution_count") is None or status != "completed" or errors:
            out.append(i)
    return out


def _cell_label(nb, index):
    if nb is None or index is None or index >= len(nb.cells):
        return "" if index is None else f"cell {index + 1}"
    cell = nb.cells[index]
    first = next((line for line in cell.source.splitlines() if line.strip() and not line.startswith("#")), "")
    count = cell.get("execution_count")
    return f"cell {index + 1} of {len(nb.cells)}" + (f" (In [{count}])" if count else "") + f": {first.strip()[:70]}"


def _write_notebook(nb, path):
    import nbformat

    with atomic_path(path) as tmp:
        nbformat.write(nb, str(tmp))


def run_stage(notebook, profile, injected, kernel, stopper, notebook_dir=None, dirs=None,
              heartbeat=HEARTBEAT_SECONDS):
    """Execute one notebook; returns its wall time, or raises StageFailed (partial notebook kept
    under build/failed/<profile>/, the previous executed notebook untouched)."""
    import nbformat
    import papermill
    from papermill.engines import papermill_engines

    source = (NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / notebook
    dirs = PROFILE_DIRS[profile] if dirs is None else dirs
    final = repo_path(dirs["notebook_dir"]) / notebook
    running = repo_path(dirs.get("running_dir", f"{RUNNING_DIR}/{profile}")) / notebook
    failed_dir = repo_path(dirs.get("failed_dir", f"{FAILED_DIR}/{profile}"))
    running.parent.mkdir(parents=True, exist_ok=True)
    running.unlink(missing_ok=True)
    label = f"[{profile}] {notebook}"
    clock = _Clock(label, len(nbformat.read(str(source), as_version=4).cells) + 1)  # + injected cell
    engine_name = f"gan-rl-tracking-{id(clock)}"
    papermill_engines.register(engine_name, _engine(clock, stopper))
    beat = threading.Thread(target=clock.heartbeat, args=(heartbeat,), daemon=True)
    beat.start()
    values = {**parameters_cell(source), **injected}
    inputs = fingerprints(notebook, values, "inputs")  # what this run reads, as it is now
    stopper.stage_running.set()
    error = None
    start = time.perf_counter()
    try:
        papermill.execute_notebook(
            str(source), str(running), parameters=injected, kernel_name=kernel, engine_name=engine_name,
            cwd=str(source.parent), progress_bar=False, stdout_file=_Output(sys.stdout, clock),
            stderr_file=_Output(sys.stderr, clock))
    except BaseException as err:  # noqa: BLE001 - every way of stopping is reported the same way
        error = err
    finally:
        stopper.stage_running.clear()
        clock.done.set()
        papermill_engines._engines.pop(engine_name, None)
    seconds = time.perf_counter() - start
    nb = nbformat.read(str(running), as_version=4) if running.exists() else None
    unfinished = unfinished_cells(nb) if nb is not None else []
    if error is None and nb is not None and not unfinished:
        nb.metadata.setdefault("papermill", {}).update(input_path=relative(source), output_path=relative(final))
        # the artifacts this run read and wrote, so a later change of either shows (tests/test_pipeline.py)
        nb.metadata["pipeline"] = dict(status="completed", inputs=inputs,
                                       outputs=fingerprints(notebook, values, "outputs"))
        _write_notebook(nb, final)
        running.unlink()
        return seconds
    # -------------------------------------------------- a failed or interrupted stage
    if error is None and nb is None:
        error = RuntimeError("papermill wrote no notebook")
    cell = getattr(error, "cell_index", None)
    if cell is None and unfinished:
        cell = unfinished[0]
    detail = ""
    if stopper.signum:
        headline = f"interrupted by {signal.Signals(stopper.signum).name}"
    elif error is not None:
        name = getattr(error, "ename", type(error).__name__)
        value = str(getattr(error, "evalue", error)).strip()
        headline, detail = "failed", f"{name}: {value.splitlines()[0] if value else ''}"
    else:
        headline = f"left cells {[i + 1 for i in unfinished]} unfinished"
    if getattr(error, "source", None) is not None:  # papermill's error knows the cell (before its marker cells)
        first = next((ln for ln in error.source.splitlines() if ln.strip() and not ln.startswith("#")), "")
        count = f" (In [{error.exec_count}])" if getattr(error, "exec_count", None) else ""
        where = f"cell {cell + 1}{count}: {first.strip()[:70]}"
    else:
        where = _cell_label(nb, cell)
    failed_dir.mkdir(parents=True, exist_ok=True)
    stem = notebook.removesuffix(".ipynb")
    kept = failed_dir / f"{stem}.FAILED.ipynb"
    report = failed_dir / f"{stem}.FAILED.txt"
    message = f"stage {notebook} {headline}" + (f" in {where}" if where else "") + (f"\n  {detail}" if detail else "")
    if nb is not None:
        nb.metadata["pipeline"] = dict(status="failed", message=message, unfinished_cells=[i + 1 for i in unfinished])
        _write_notebook(nb, kept)
        running.unlink(missing_ok=True)
    with atomic_path(report) as tmp:
        tmp.write_text(message + "\n\n" + (str(error) if error is not None else "") + "\n")
    untouched = (f"{relative(final)} is untouched" if final.exists() else f"no {relative(final)} was written")
    kept_text = f"partial notebook: {relative(kept)}" if nb is not None else "no partial notebook"
    raise StageFailed(f"{message}\n  {kept_text}; papermill's error: {relative(report)}; {untouched}",
                      exit_code=stopper.exit_code or 1)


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


def run(profile, only=None, overrides=None, notebook_dir=None, registry=None, dirs=None, with_report=True,
        grace=GRACE_SECONDS, heartbeat=HEARTBEAT_SECONDS):
    """Execute the selected notebooks in order; returns their wall times in seconds.

    Raises PipelineError (bad input, before anything runs) or StageFailed."""
    stages = plan(profile, only, overrides, notebook_dir, registry, dirs)
    dirs = PROFILE_DIRS[profile] if dirs is None else dirs
    kernel = ensure_kernel()
    repo_path(dirs["notebook_dir"]).mkdir(parents=True, exist_ok=True)
    timings = {}
    with Stopper(grace) as stopper:
        for notebook, injected in stages:
            if stopper.signum:
                raise StageFailed(f"stopped by {signal.Signals(stopper.signum).name} before stage {notebook}",
                                  exit_code=stopper.exit_code)
            shown = ", ".join(f"{k}={v!r}" for k, v in injected.items())
            print(f"[{profile}] {notebook} ({shown})", flush=True)
            seconds = run_stage(notebook, profile, injected, kernel, stopper, notebook_dir, dirs, heartbeat)
            timings[notebook] = round(seconds, 1)
            print(f"[{profile}] {notebook} done in {timings[notebook]} s", flush=True)
        timing_file = write_timings(profile, timings, dirs)
        if with_report:
            from helpers.run import readme as report

            readme = dirs["readme"]
            print(f"[{profile}] report: rebuilding the results section of {readme} from "
                  f"{relative(repo_path(dirs['results_dir']))}/ (tables 4.1-4.4 from reward_runs.csv and "
                  f"a2c_runs.csv, wall times from {timing_file.name})", flush=True)
            a2c = resolved_parameters("05_a2c_warm_start.ipynb", profile, overrides)
            path = report.write(readme, dirs["results_dir"], n_boot=a2c["n_boot"], seed=a2c["seed"])
            print(f"[{profile}] report: wrote {relative(path)}", flush=True)
        if stopper.signum:
            raise StageFailed(f"stopped by {signal.Signals(stopper.signum).name} after the last stage",
                              exit_code=stopper.exit_code)
    return timings


def describe_stages(registry=None, notebook_dir=None):
    registry = NOTEBOOKS if registry is None else registry
    lines = []
    for nb in registry:
        values = parameters_cell((NOTEBOOK_DIR if notebook_dir is None else notebook_dir) / nb)
        quick = registry[nb].get("quick", {})
        lines.append(f"{nb}\n  parameters: " + ", ".join(f"{k}={v!r}" for k, v in values.items())
                     + ("\n  quick profile: " + ", ".join(f"{k}={v!r}" for k, v in quick.items()) if quick else ""))
    return "\n".join(lines)


def main(argv=None, notebook_dir=None, registry=None, dirs=None, grace=GRACE_SECONDS, heartbeat=HEARTBEAT_SECONDS):
    parser = argparse.ArgumentParser(prog="python -m helpers.run.pipeline", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", choices=sorted(PROFILE_DIRS), default="paper")
    parser.add_argument("--only", nargs="*", metavar="NOTEBOOK",
                        help="notebooks to run, e.g. 02_reward_gan (default: all, in order)")
    parser.add_argument("-p", "--parameter", nargs=2, action="append", metavar=("NAME", "VALUE"), default=[],
                        help="set a notebook parameter (not with --profile paper); VALUE is a Python literal")
    parser.add_argument("--no-report", action="store_true", help="do not rewrite the README's results section")
    parser.add_argument("--list", action="store_true", help="list the stages and their parameters, then stop")
    parser.add_argument("--register-kernel", action="store_true",
                        help=f"register the {KERNEL_NAME!r} kernel in this environment, then stop")
    args = parser.parse_args(argv)
    if args.register_kernel:
        print(f"kernel {ensure_kernel()!r} runs {sys.executable}")
        return 0
    if args.list:
        print(describe_stages(registry, notebook_dir))
        return 0
    overrides = {name: parse_value(value) for name, value in args.parameter}
    try:
        run(args.profile, args.only, overrides, notebook_dir, registry, dirs, with_report=not args.no_report,
            grace=grace, heartbeat=heartbeat)
    except PipelineError as err:
        parser.exit(2, f"pipeline: error: {err}\n")
    except StageFailed as err:
        print(f"pipeline: {err}", file=sys.stderr, flush=True)
        return err.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
