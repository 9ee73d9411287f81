"""Which videos a batch analyzes and which of their runs are already complete (the batch's plan; ``pgv.batch``)."""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pgv.batch import DEFAULT_PATTERNS, STATUS_SKIPPED
from pgv.errors import InputError, UsageError
from pgv.perceptibility.params import AnalysisParams
from pgv.reports.layout import OVERLAY_NAME, segment_dir_name
from pgv.reports.manifest import MANIFEST_NAME, STATUS_COMPLETE, file_sha256, read_manifest
from pgv.result import RunResult

__all__ = ["BatchPlan", "BatchVideo", "Job", "completed_run", "find_videos", "plan_batch"]

#: Positional arguments of :func:`pgv.batch.job.run_video`: video, run folder, parameters, overlay, plot.
Job = tuple[str, str, AnalysisParams, bool, bool]


@dataclass(frozen=True)
class BatchVideo:
    """One video of a batch: ``name`` (its path in the archive, POSIX), ``path`` and ``run_dir`` (both absolute)."""

    name: str
    path: Path
    run_dir: Path


def _absolute(path: Path) -> Path:
    """Absolute and normalized, without resolving symbolic links (the names the user sees are kept)."""
    return Path(os.path.abspath(path))


def _read_list(list_file: Path) -> list[Path]:
    """Absolute paths of a list file's entries: one per line, blank lines and ``#`` lines ignored."""
    try:
        data = list_file.read_bytes()
    except FileNotFoundError:
        raise InputError(f"video list {list_file} does not exist") from None
    except OSError as exc:
        raise InputError(f"video list {list_file} cannot be read: {exc.strerror or exc}") from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"video list {list_file} is UTF-16; save it as UTF-8 (one path per line)")
    data = data.removeprefix(b"\xef\xbb\xbf")  # the byte-order mark some editors put first, not part of a name
    if b"\0" in data:
        raise InputError(f"video list {list_file} is not a text file (it holds NUL bytes)")
    # Entries are file names, decoded as the file system decodes them: bytes that are not UTF-8 (a Latin-1 name)
    # name the file that has those bytes.
    entries = (os.fsdecode(line).strip() for line in data.splitlines())
    return [_absolute(list_file.parent / e) for e in entries if e and not e.startswith("#")]


def _search(archive: Path, patterns: Sequence[str], out: Path) -> list[Path]:
    """Videos under ``archive`` whose name matches a pattern, sorted by path, skipping hidden entries and ``out``."""
    if not archive.exists():
        raise InputError(f"archive {archive} does not exist")
    if not archive.is_dir():
        raise UsageError(f"{archive} is not a folder; give the videos of a list file with --list")
    lowered = [p.lower() for p in patterns]
    out_real = os.path.realpath(out)
    found = []
    for folder, dirs, files in os.walk(archive):
        if _is_run_folder(Path(folder)):  # pgv's own outputs (an overlay.mp4) are never inputs
            dirs.clear()
            continue
        dirs[:] = [d for d in dirs if not d.startswith(".") and os.path.realpath(os.path.join(folder, d)) != out_real]
        found += [
            Path(folder) / name
            for name in files
            if not name.startswith(".") and any(fnmatch.fnmatchcase(name.lower(), p) for p in lowered)
        ]
    return sorted(found)


def _is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` is a run folder (it holds a run manifest): what it holds is pgv's output, not a dive."""
    return (folder / MANIFEST_NAME).is_file()


def _relative(path: Path, root: Path) -> Path:
    return path.relative_to(root) if path.is_relative_to(root) else path.relative_to(path.anchor)


def find_videos(
    archives: Sequence[Path],
    out: Path,
    *,
    list_file: Path | None = None,
    patterns: Sequence[str] = DEFAULT_PATTERNS,
) -> list[BatchVideo]:
    """The videos of the archive folders (searched recursively) and of a list file, each with its run folder.

    Parameters
    ----------
    archives : sequence of Path
        Folders searched recursively for files whose name matches one of ``patterns`` (case-insensitive).
    out : Path
        The batch's output folder; run folders go under it, mirroring the archive (see the module docstring).
    list_file : Path, optional
        Text file of videos, one path per line (``#`` lines are comments), relative to the file's folder. Listed
        files are taken whatever their name; a missing one fails when analyzed, like any unreadable video.
    patterns : sequence of str
        Shell-style patterns of video file names.

    Returns
    -------
    list of BatchVideo
        Archives in the order given (each sorted by path), then the list in its order. A file reached twice is
        listed once.

    Raises
    ------
    InputError
        If an archive or the list file does not exist, or no video is found.
    UsageError
        If an archive is not a folder, or two videos would share a run folder (``dive1.mp4`` and ``dive1.mov``).
    """
    out = _absolute(out)
    sources = [(_absolute(a), _search(_absolute(a), patterns, out)) for a in archives]
    if list_file is not None:
        sources.append((_absolute(list_file).parent, _read_list(list_file)))
    videos: dict[str, BatchVideo] = {}
    owners: dict[Path, str] = {}
    for root, paths in sources:
        prefix = Path(root.name) if len(sources) > 1 else Path()
        for path in paths:
            if _is_run_folder(path.parent):  # a listed overlay.mp4 of a run: pgv's output, not a dive
                continue
            rel = _relative(path, root)
            video = BatchVideo((prefix / rel).as_posix(), path, out / prefix / rel.with_suffix(""))
            key = os.path.realpath(path)
            if key in videos:
                continue
            if video.run_dir in owners:
                raise UsageError(
                    f"{owners[video.run_dir]} and {video.name} would share the run folder {video.run_dir}; "
                    "rename one, or run them in separate batches"
                )
            owners[video.run_dir] = video.name
            videos[key] = video
    if not videos:
        searched = [str(a) for a in archives] + ([str(list_file)] if list_file is not None else [])
        raise InputError(f"no videos found in {', '.join(searched)} (patterns {' '.join(patterns)})")
    return list(videos.values())


def completed_run(video: BatchVideo, params: AnalysisParams, *, overlay: bool = False) -> RunResult | None:
    """The ``skipped`` record of a video whose run folder is already complete for this file and these parameters.

    Returns ``None`` when the video needs analyzing: no readable manifest, a status other than ``complete``,
    another input, other parameters, no overlay when ``overlay`` is asked for, or a table or the overlay missing.
    The input is the same when its size is the recorded one and so is its modification time (as ``make`` and
    ``rsync`` judge); a file whose time differs (a copy, a ``touch``) is hashed and compared with the recorded
    SHA-256. So a rerun over an archive reads no video it has analyzed, instead of hashing terabytes.
    """
    try:
        manifest = read_manifest(video.run_dir)
    except InputError:
        return None
    recorded = manifest.get("input", {})
    if (
        manifest["status"] != STATUS_COMPLETE
        or manifest.get("parameters") != params.to_dict()
        or (overlay and not manifest.get("outputs", {}).get("overlay"))
    ):
        return None
    try:
        stat = video.path.stat()
        if recorded.get("size_bytes") != stat.st_size:
            return None
        if recorded.get("mtime_ns") != stat.st_mtime_ns and recorded.get("sha256") != file_sha256(video.path):
            return None
    except OSError:
        return None
    if not _outputs_in_place(video.run_dir, manifest, overlay=overlay):
        return None
    frames = manifest.get("counts", {}).get("frames_analyzed", 0)
    return RunResult(str(video.path), str(video.run_dir), STATUS_SKIPPED, frames, warnings=manifest.get("warnings", []))


def _outputs_in_place(run_dir: Path, manifest: Mapping[str, object], *, overlay: bool) -> bool:
    """Whether the files a complete manifest promises are there (a table or an overlay deleted since is redone)."""
    try:
        segments = [int(s["index"]) for s in manifest["segments"]]  # type: ignore[attr-defined, index]
        tables = list(manifest.get("outputs", {}).get("tables", []))  # type: ignore[attr-defined]
    except (KeyError, TypeError, ValueError):
        return False
    files = [run_dir / segment_dir_name(k) / t for k in segments for t in tables]
    if overlay:
        files.append(run_dir / OVERLAY_NAME)
    return bool(files) and all(f.is_file() for f in files)


@dataclass(frozen=True)
class BatchPlan:
    """What a batch will do: its videos, how to analyze them, and which ones are skipped as already complete."""

    out: Path
    videos: tuple[BatchVideo, ...]
    params: AnalysisParams
    overlay: bool = False
    plot: bool = False
    #: index into ``videos`` -> the ``skipped`` record of a run already complete
    skipped: Mapping[int, RunResult] = field(default_factory=dict)

    @property
    def todo(self) -> list[int]:
        """Indices of the videos to analyze."""
        return [i for i in range(len(self.videos)) if i not in self.skipped]

    def job(self, index: int) -> Job:
        """The positional arguments of :func:`pgv.batch.job.run_video` for video ``index``."""
        video = self.videos[index]
        return str(video.path), str(video.run_dir), self.params, self.overlay, self.plot


def plan_batch(
    archives: Sequence[Path],
    out: Path,
    params: AnalysisParams,
    *,
    list_file: Path | None = None,
    patterns: Sequence[str] = DEFAULT_PATTERNS,
    force: bool = False,
    overlay: bool = False,
    plot: bool = False,
) -> BatchPlan:
    """Find the videos (:func:`find_videos`) and the complete runs to skip (:func:`completed_run`, none if ``force``).

    Reads every candidate run's manifest and hashes its video; nothing is written.
    """
    videos = tuple(find_videos(archives, out, list_file=list_file, patterns=patterns))
    skipped = {} if force else {i: r for i, v in enumerate(videos) if (r := completed_run(v, params, overlay=overlay))}
    return BatchPlan(_absolute(out), videos, params, overlay, plot, skipped)
