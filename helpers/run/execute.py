"""One stage under papermill: the project's kernel, signals, heartbeat lines and failure records.

:func:`run_stage` executes one notebook into ``build/running/`` and moves it into place only when
every cell ran; a failed or interrupted stage keeps its partial notebook and papermill's error
under ``build/failed/<profile>/`` and raises :class:`StageFailed` naming the stage and the cell.
:class:`Stopper` turns SIGINT/SIGTERM into an interrupt of the running cell, then ends the kernel
and every process it started. The order of stages and their parameters are
:mod:`helpers.run.pipeline`'s.
"""

import os
import signal
import subprocess
import sys
import threading
import time

from helpers.artifacts import atomic_path, fingerprints
from helpers.paths import FAILED_DIR, PROFILE_DIRS, RUNNING_DIR, relative, repo_path
from helpers.run.provenance import provenance
from helpers.run.reshape import forget
from helpers.run.stages import NOTEBOOK_DIR, parameters_cell

HEARTBEAT_SECONDS = 50  # a running stage prints a line when it has been silent this long
GRACE_SECONDS = 20  # after SIGINT/SIGTERM, how long the running cell gets to stop by itself
KERNEL_NAME = "gan-rl-venv"
KERNEL_DISPLAY_NAME = "Python (gan-rl venv)"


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
    the kernel process alone: its Dask workers would print a traceback each, and the cell's own
    exit closes them); if the stage has not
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
        print(
            f"\npipeline: got {signal.Signals(signum).name}; interrupting the running cell", file=sys.stderr, flush=True
        )
        for p in list(self.known.values()):
            try:
                if "ipykernel" in " ".join(p.cmdline()):
                    os.kill(p.pid, signal.SIGINT)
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
                    print(
                        f"\n{self.label}: {cell} running for {_minutes(now - self.cell_start)} "
                        f"(stage {_minutes(now - self.start)})",
                        flush=True,
                    )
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


EXIT_RACE = ("Task was destroyed but it is pending!", "task: <Task pending name=")  # and "Kernel.dispatch_control"


def kernel_stderr(source, sink):
    """Copy the kernel's stderr (bytes, line by line) to ``sink``, all but one message: ipykernel's
    "Task was destroyed but it is pending!" about its control-channel task (two lines), which it
    prints when it exits during that task's wait (after an interrupted cell) and which says nothing."""
    held = None
    for raw in iter(source.readline, b""):
        line = raw.decode(errors="replace")
        if held is not None:
            if not (line.startswith(EXIT_RACE[1]) and "Kernel.dispatch_control" in line):
                sink.write(held + line)
            held = None
        elif line.startswith(EXIT_RACE[0]):
            held = line
        else:
            sink.write(line)
        sink.flush()
    if held is not None:
        sink.write(held)
        sink.flush()


def _ipc_kernel_manager():
    """A kernel manager that talks to the kernel over local IPC sockets (in Jupyter's runtime folder)
    instead of TCP ports: nothing else on the network can reach the kernel, and the kernel no longer
    warns at every stage that it runs over TCP without encryption."""
    import uuid

    from jupyter_client.manager import AsyncKernelManager
    from jupyter_core.paths import jupyter_runtime_dir

    class IPCKernelManager(AsyncKernelManager):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            os.makedirs(jupyter_runtime_dir(), exist_ok=True)
            self.transport, self.ip = "ipc", os.path.join(jupyter_runtime_dir(), f"gan-rl-{uuid.uuid4().hex[:12]}")

        async def _async_launch_kernel(self, kernel_cmd, **kw):
            # the kernel's own stderr passes through a filter (kernel_stderr) instead of straight to ours
            await super()._async_launch_kernel(kernel_cmd, **{**kw, "stderr": subprocess.PIPE})
            threading.Thread(
                target=kernel_stderr, args=(self.provisioner.process.stderr, sys.stderr), daemon=True
            ).start()

        async def _async_interrupt_kernel(self):
            # jupyter_client sends SIGINT before every shutdown request. The stage has ended by then (or
            # the Stopper has already interrupted it), so there is nothing to interrupt, and the signal
            # only makes ipykernel log "KeyboardInterrupt caught in kernel" or drop a pending task.
            if not self.shutting_down:
                await super()._async_interrupt_kernel()

    return IPCKernelManager


def run_stage(notebook, profile, injected, kernel, stopper, notebook_dir=None, dirs=None, heartbeat=HEARTBEAT_SECONDS):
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
    ran = provenance()  # the code's commit and the machine, as the run starts
    stopper.stage_running.set()
    error = None
    start = time.perf_counter()
    try:
        papermill.execute_notebook(
            str(source),
            str(running),
            parameters=injected,
            kernel_name=kernel,
            engine_name=engine_name,
            cwd=str(source.parent),
            progress_bar=False,
            stdout_file=_Output(sys.stdout, clock),
            stderr_file=_Output(sys.stderr, clock),
            kernel_manager_class=_ipc_kernel_manager(),
        )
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
        # the artifacts this run read and wrote, so a later change of either shows (tests/run/test_pipeline.py)
        nb.metadata["pipeline"] = dict(
            status="completed",
            **ran,
            seconds=round(seconds, 1),
            inputs=inputs,
            outputs=fingerprints(notebook, values, "outputs"),
        )
        _write_notebook(nb, final)
        running.unlink()
        if "results_dir" in values:  # this run wrote its tables in today's shape: no reshaping to follow back
            forget(notebook, repo_path(values["results_dir"]))
        stem = notebook.removesuffix(".ipynb")  # an older failure of this stage is no longer the news
        for old in (failed_dir / f"{stem}.FAILED.ipynb", failed_dir / f"{stem}.FAILED.txt"):
            old.unlink(missing_ok=True)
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
    untouched = f"{relative(final)} is untouched" if final.exists() else f"no {relative(final)} was written"
    kept_text = f"partial notebook: {relative(kept)}" if nb is not None else "no partial notebook"
    raise StageFailed(
        f"{message}\n  {kept_text}; papermill's error: {relative(report)}; {untouched}",
        exit_code=stopper.exit_code or 1,
    )
