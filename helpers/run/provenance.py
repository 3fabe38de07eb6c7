"""Where a run ran: the commit of its code and the machine's CPU, kept in every executed notebook's metadata.

A paper run writes the record (``data/``, ``results/``, the README), never code, so the commit names the
code exactly when no other file differs from it (``uncommitted`` lists those that do). Committing a record
changes the commit but not the code: :func:`same_code` tells two commits of one code apart from two codes.
"""

import os
import platform
import subprocess

from helpers.paths import ROOT

RECORD = ("data", "results", "README.md")  # what the pipeline itself writes: not part of the code of a run


def _git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout


def commit():
    """(sha of HEAD, the files outside RECORD that differ from it or are untracked); (None, []) outside git."""
    try:
        sha = _git("rev-parse", "HEAD").strip()
        status = _git("status", "--porcelain", "--", ".", *(f":(exclude){path}" for path in RECORD))
    except (OSError, subprocess.CalledProcessError):
        return None, []
    return sha, sorted(line[3:] for line in status.splitlines())


def same_code(a, b):
    """Whether commits ``a`` and ``b`` hold the same files outside RECORD (False if either is unknown)."""
    if not a or not b:
        return False
    if a == b:
        return True
    try:
        _git("diff", "--quiet", a, b, "--", ".", *(f":(exclude){path}" for path in RECORD))
    except (OSError, subprocess.CalledProcessError):
        return False
    return True


def _cpuinfo():
    """The first processor's fields in /proc/cpuinfo ({} where there is none)."""
    try:
        with open("/proc/cpuinfo") as info:
            text = info.read().split("\n\n")[0]
    except OSError:
        return {}
    return {k.strip(): v.strip() for k, _, v in (line.partition(":") for line in text.splitlines())}


def cpu_kind():
    """The CPU's vendor, family and model ("AuthenticAMD-26-2"): one kind rounds TensorFlow's kernels alike."""
    info = _cpuinfo()
    if not info.get("vendor_id"):
        return platform.machine() or "unknown"
    return f"{info['vendor_id']}-{info.get('cpu family', '?')}-{info.get('model', '?')}"


def cpu_model():
    """The CPU's model name with its family and model ("AMD EPYC (family 26, model 2)"), else what Python knows."""
    info = _cpuinfo()
    if not info.get("model name"):
        return platform.processor() or platform.machine()
    return f"{info['model name']} (family {info.get('cpu family', '?')}, model {info.get('model', '?')})"


def provenance():
    """{commit, uncommitted, cpu, cores} of this checkout and machine, as each executed notebook records them."""
    sha, changed = commit()
    return dict(commit=sha, uncommitted=changed, cpu=cpu_model(), cores=os.cpu_count())


def describe(record):
    """A record of :func:`provenance` in a few words: "fd1eb16 on AMD EPYC, 2 cores", "+3 uncommitted files"."""
    if not record or not record.get("commit"):
        return "not recorded"
    extra = len(record.get("uncommitted", ()))
    dirty = f" +{extra} uncommitted file{'s' * (extra != 1)}" if extra else ""
    return f"{record['commit'][:7]}{dirty} on {record['cpu']}, {record['cores']} cores"
