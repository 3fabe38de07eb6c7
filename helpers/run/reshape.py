"""Committed tables reshaped after their run, on the record: columns renamed to the one comparison schema
(``helpers.comparison.RECORD``) and verdict words recomputed, with every number kept.

A stage's executed copy records the sha256 of each table it wrote; a table reshaped later no longer has
it. :func:`reshape` rewrites the table and writes, in ``results/reshaped/NN.json``, the digest the run
recorded, the digest now, the renames and why, so that ``tests/run/test_pipeline.py`` can follow the chain
from what the run wrote to what is committed. A rerun of the stage (``make reproduce``) writes the new
shape itself, and the pipeline drops the stage's entries when it finishes (:func:`forget`).
"""

import json

import nbformat

from helpers.artifacts import atomic_path, digest, load_csv, save_csv
from helpers.paths import ROOT, relative, repo_path


def ledger_path(stage, results=ROOT / "results"):
    return results / "reshaped" / f"{stage[:2]}.json"


def ledger(results=ROOT / "results"):
    """{repository-relative path: entry} over every stage's ledger file."""
    files = sorted((results / "reshaped").glob("*.json"))
    return {path: entry for f in files for path, entry in json.loads(f.read_text()).items()}


def recorded_digest(notebook, path, results=ROOT / "results"):
    """The sha256 that ``results/<notebook>``'s run recorded for the table ``path`` it wrote."""
    meta = nbformat.read(str(results / notebook), as_version=4).metadata["pipeline"]
    return meta["outputs"][relative(path)]


def reshape(notebook, path, renames, why, transform=None, results=ROOT / "results"):
    """Rename the columns of the committed table ``path`` (written by ``notebook``) by ``renames`` ({old: new}),
    then apply ``transform(frame) -> frame`` (e.g. recomputed verdicts), and record both in the stage's ledger.
    Refuses a table the run's record does not know, so nothing unrecorded looks as if a run had made it."""
    path = repo_path(path)
    key = relative(path)
    book = ledger_path(notebook, results)
    entries = json.loads(book.read_text()) if book.exists() else {}
    first = entries.get(key, {"recorded": recorded_digest(notebook, path, results), "renamed": {}, "why": []})
    if digest(path) != first.get("now", first["recorded"]):
        raise ValueError(
            f"{key} is neither what results/{notebook} recorded nor what the ledger says it became: "
            "restore it from git before reshaping it"
        )
    frame = load_csv(path, allow_empty=True).rename(columns=renames)
    frame = transform(frame) if transform else frame
    save_csv(path, frame)
    first["renamed"] = {**first["renamed"], **renames}
    first["why"] = [*first["why"], why]
    first["now"] = digest(path)
    entries[key] = first
    book.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(book) as tmp:
        tmp.write_text(json.dumps(entries, indent=1, ensure_ascii=False) + "\n")
    return frame


def forget(notebook, results=ROOT / "results"):
    """Drop ``notebook``'s ledger: its rerun wrote every table in the new shape."""
    ledger_path(notebook, results).unlink(missing_ok=True)


def followed(recorded, path, entries):
    """Whether the committed ``path`` is what a run recorded as ``recorded``: unchanged, or reshaped from it."""
    entry = entries.get(path)
    now = digest(ROOT / path)
    return now == recorded or (entry is not None and entry["recorded"] == recorded and entry["now"] == now)
