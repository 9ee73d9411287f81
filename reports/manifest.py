"""The run manifest ``RUN/run.json`` (design §8): what was analyzed, how, and whether the run is complete.

The manifest is written atomically at the start of a run with ``status = "running"`` and rewritten at the
end with ``"complete"`` (only once every table is in place), ``"failed"`` or ``"interrupted"``. A run
killed outright (SIGKILL, power loss) therefore stays ``"running"``: never mistaken for a complete one.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from pgv.atomic import write_text_atomic
from pgv.errors import InputError
from pgv.reports.layout import MANIFEST_NAME

__all__ = [
    "MANIFEST_NAME",
    "STATUS_COMPLETE",
    "STATUS_FAILED",
    "STATUS_INTERRUPTED",
    "STATUS_RUNNING",
    "file_sha256",
    "read_manifest",
    "require_complete",
    "write_manifest",
]

STATUS_RUNNING = "running"
STATUS_COMPLETE = "complete"
STATUS_FAILED = "failed"
STATUS_INTERRUPTED = "interrupted"
_STATUSES = (STATUS_RUNNING, STATUS_COMPLETE, STATUS_FAILED, STATUS_INTERRUPTED)
#: Format version of run.json, bumped when a field changes meaning.
MANIFEST_FORMAT = 1


def file_sha256(path: str | os.PathLike[str], chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def write_manifest(run_dir: str | os.PathLike[str], manifest: dict[str, Any]) -> None:
    """Write ``manifest`` as ``RUN/run.json`` atomically (sorted keys, 2-space indent, trailing newline)."""
    if manifest.get("status") not in _STATUSES:
        raise ValueError(f"manifest status must be one of {_STATUSES}, got {manifest.get('status')!r}")
    text = json.dumps({"format": MANIFEST_FORMAT, **manifest}, indent=2, sort_keys=True, allow_nan=False)
    write_text_atomic(Path(run_dir) / MANIFEST_NAME, text + "\n")


def read_manifest(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Read ``RUN/run.json``.

    Raises
    ------
    InputError
        If ``run_dir`` is not a folder, has no manifest, or the manifest is not a pgv manifest.
    """
    run = Path(run_dir)
    if not run.is_dir():
        raise InputError(f"{run}: not a folder")
    path = run / MANIFEST_NAME
    if not path.is_file():
        raise InputError(f"{run}: not a pgv run folder (no {MANIFEST_NAME})")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: unreadable manifest ({exc})") from None
    except RecursionError:
        raise InputError(f"{path}: unreadable manifest (JSON nested too deeply)") from None
    if not isinstance(manifest, dict) or manifest.get("status") not in _STATUSES or "segments" not in manifest:
        raise InputError(f"{path}: not a pgv manifest")
    if manifest.get("format") != MANIFEST_FORMAT or isinstance(manifest.get("format"), bool):
        raise InputError(f"{path}: format {manifest.get('format')!r} is not the manifest format this pgv reads "
                         f"({MANIFEST_FORMAT}); written by pgv {manifest.get('pgv_version', '(unknown version)')}")
    return manifest


def require_complete(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Read the manifest and insist the run is complete (raises :class:`InputError` otherwise)."""
    manifest = read_manifest(run_dir)
    if manifest["status"] != STATUS_COMPLETE:
        raise InputError(f"{run_dir}: run is not complete (status {manifest['status']})")
    return manifest
