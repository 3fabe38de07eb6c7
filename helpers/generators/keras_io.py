"""Reproducible .keras archives (the same weights give the same bytes): Keras stamps the save time into
``metadata.json`` and the zip entries and numbers shared objects in ``config.json`` by memory address;
:func:`deterministic_keras_archive` removes all three."""

import json
import zipfile


def deterministic_keras_archive(path):
    """Rewrite a .keras zip in place with fixed entry times, no ``date_saved`` in its metadata and
    shared-object ids renumbered 1, 2, ... in order of appearance (same sharing, no addresses)."""
    with zipfile.ZipFile(path) as archive:
        entries = [(info, archive.read(info.filename)) for info in archive.infolist()]
    with zipfile.ZipFile(path, "w") as archive:
        for info, data in entries:
            if info.filename == "metadata.json":
                metadata = json.loads(data)
                metadata.pop("date_saved", None)
                data = json.dumps(metadata, sort_keys=True).encode()
            elif info.filename == "config.json":
                data = json.dumps(renumber_shared_objects(json.loads(data), {})).encode()
            fixed = zipfile.ZipInfo(info.filename, date_time=(1980, 1, 1, 0, 0, 0))
            fixed.compress_type, fixed.external_attr = info.compress_type, info.external_attr
            archive.writestr(fixed, data)


def renumber_shared_objects(node, ids):
    """A copy of a Keras config with every ``shared_object_id`` replaced by its rank of first appearance."""
    if isinstance(node, list):
        return [renumber_shared_objects(v, ids) for v in node]
    if not isinstance(node, dict):
        return node
    return {
        k: ids.setdefault(v, len(ids) + 1) if k == "shared_object_id" else renumber_shared_objects(v, ids)
        for k, v in node.items()
    }
