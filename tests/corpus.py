"""Broken and degenerate inputs for the bad-input, interruption and fuzz tests (design §13), made on the fly.

Valid videos are written with OpenCV's ``mp4v`` encoder, the one pgv itself uses. Broken ones are made from
them in Python, knowing just enough of the MP4 (ISO-BMFF) layout: a file is a sequence of boxes (4-byte
big-endian size, 4-byte type), the frames live in ``mdat`` and the index that locates them in ``moov``.
OpenCV writes ``moov`` last, as cameras do, so a cut-off file has no index at all; :func:`faststart` moves it
first (as ``ffmpeg -movflags faststart`` does) so that a cut-off file still decodes up to the cut.

:func:`check_run_folder` asserts what pgv promises about a run folder whatever happened to the run.
"""

from __future__ import annotations

import csv
import struct
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from pgv.perceptibility.classify import STATUS_OK, STATUS_TIED, STATUSES
from pgv.reports.manifest import MANIFEST_NAME, STATUS_COMPLETE, STATUS_RUNNING, read_manifest
from pgv.reports.tables import OVERALL, SCHEMAS, segment_dir_name

#: Boxes that hold other boxes, on the way from ``moov`` to the sample tables.
_CONTAINERS = frozenset({b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"dinf"})


def write_video(path: Path, frames: Sequence[NDArray[np.uint8]], fps: float = 10.0) -> Path:
    """Write ``frames`` (all ``(H, W, 3)`` BGR, or all ``(H, W)`` grey) to ``path`` as ``mp4v`` MP4."""
    height, width = frames[0].shape[:2]
    colour = frames[0].ndim == 3
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height), isColor=colour)
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write {path}")
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def reef_frames(n: int, width: int, height: int, *, seed: int = 0, noise: float = 0.0) -> list[NDArray[np.uint8]]:
    """``n`` frames panning slowly across a smooth random colour texture: salient, trackable, cheap to make.

    The texture is drawn coarse and enlarged, so it looks the same at any frame size and costs little at 4K.
    ``noise`` is the standard deviation of per-frame sensor noise (grey levels); with some, every frame costs the
    encoder about as many bytes as the first, so a cut at x% of the file falls about x% into the frames.
    """
    rng = np.random.default_rng(seed)
    pan = 2 * n + 8  # the view slides 2 px right and 1 px down a frame
    cell = max(1, min(width, height) // 24)
    coarse = rng.integers(0, 256, ((height + pan) // cell + 1, (width + pan) // cell + 1, 3), dtype=np.uint8)
    coarse = cv2.normalize(cv2.GaussianBlur(coarse, (0, 0), 2.0), None, 0, 255, cv2.NORM_MINMAX)
    texture = cv2.resize(coarse, (coarse.shape[1] * cell, coarse.shape[0] * cell), interpolation=cv2.INTER_CUBIC)
    frames = []
    for i in range(n):
        frame = texture[i : i + height, 2 * i : 2 * i + width]
        if noise:
            frame = np.clip(frame + rng.normal(0.0, noise, frame.shape), 0, 255).astype(np.uint8)
        frames.append(np.ascontiguousarray(frame))
    return frames


def _boxes(data: bytes | bytearray, start: int, end: int) -> Iterator[tuple[bytes, int, int, int]]:
    """``(type, offset, header length, size)`` of each box in ``data[start:end]``."""
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack(">I4s", data[pos : pos + 8])
        header = 8
        if size == 1:
            size, header = struct.unpack(">Q", data[pos + 8 : pos + 16])[0], 16
        elif size == 0:
            size = end - pos
        yield kind, pos, header, size
        pos += size


def _tables(data: bytes | bytearray) -> dict[bytes, tuple[int, int]]:
    """Payload ``(start, end)`` of the first track's ``stco``/``co64``, ``stsz`` and ``stsc`` boxes."""
    found: dict[bytes, tuple[int, int]] = {}

    def walk(start: int, end: int) -> None:
        for kind, pos, header, size in _boxes(data, start, end):
            if kind in _CONTAINERS:
                walk(pos + header, pos + size)
            elif kind in (b"stco", b"co64", b"stsz", b"stsc"):
                found.setdefault(kind, (pos + header, pos + size))

    walk(0, len(data))
    return found


def _chunk_offsets(data: bytes | bytearray) -> tuple[str, int, int]:
    """``(struct format, first entry offset, count)`` of the chunk-offset table."""
    tables = _tables(data)
    fmt = ">I" if b"stco" in tables else ">Q"
    start, _ = tables[b"stco" if fmt == ">I" else b"co64"]
    (count,) = struct.unpack(">I", data[start + 4 : start + 8])
    return fmt, start + 8, count


def faststart(data: bytes) -> bytes:
    """The same MP4 with its index (``moov``) moved before the frames (``mdat``), chunk offsets shifted to match."""
    top = [(kind, data[pos : pos + size]) for kind, pos, _, size in _boxes(data, 0, len(data))]
    moov = bytearray(next(box for kind, box in top if kind == b"moov"))
    fmt, first, count = _chunk_offsets(moov)
    width = struct.calcsize(fmt)
    for i in range(first, first + count * width, width):
        moov[i : i + width] = struct.pack(fmt, struct.unpack(fmt, moov[i : i + width])[0] + len(moov))
    out = bytearray()
    for kind, box in top:
        if kind == b"mdat":
            out += moov
        if kind != b"moov":
            out += box
    return bytes(out)


def sample_ranges(data: bytes) -> list[tuple[int, int]]:
    """Byte range ``(offset, size)`` of every frame (sample) of the first track, in decoding order."""
    tables = _tables(data)
    fmt, first, count = _chunk_offsets(data)
    width = struct.calcsize(fmt)
    chunks = [struct.unpack(fmt, data[i : i + width])[0] for i in range(first, first + count * width, width)]
    start, _ = tables[b"stsz"]
    fixed, n = struct.unpack(">II", data[start + 4 : start + 12])
    sizes = [fixed] * n if fixed else list(struct.unpack(f">{n}I", data[start + 12 : start + 12 + 4 * n]))
    start, _ = tables[b"stsc"]
    (entries,) = struct.unpack(">I", data[start + 4 : start + 8])
    runs = [struct.unpack(">III", data[start + 8 + 12 * i : start + 20 + 12 * i])[:2] for i in range(entries)]
    out: list[tuple[int, int]] = []
    for chunk, offset in enumerate(chunks, start=1):
        per_chunk = next(per for first_chunk, per in reversed(runs) if first_chunk <= chunk)
        for _ in range(per_chunk):
            size = sizes[len(out)]
            out.append((offset, size))
            offset += size
    return out


def corrupt_samples(data: bytes, frames: Sequence[int], *, seed: int = 0) -> bytes:
    """``data`` with the given frames' bytes overwritten by random junk (the index left intact)."""
    rng = np.random.default_rng(seed)
    out = bytearray(data)
    ranges = sample_ranges(data)
    for k in frames:
        offset, size = ranges[k]
        out[offset : offset + size] = rng.bytes(size)
    return bytes(out)


def check_run_folder(run_dir: Path) -> dict[str, Any] | None:
    """Assert what pgv promises of a run folder, whatever happened to the run (design §8, §13); return its manifest.

    No manifest (the run never started): no table either; returns None. A complete run: every segment of the
    manifest holds exactly its three tables under their final names, each with its schema's header and rows of
    that width, one ``overall.csv`` row per analyzed frame, every ``status`` a known one and as many classified
    frames as the manifest counts. A run that is not complete: no table under a final name, and unless it was
    killed outright (still ``running``) no temporary file either.
    """
    finals = sorted(run_dir.glob("segment_*/*.csv"))
    if not (run_dir / MANIFEST_NAME).exists():
        assert not finals, f"tables without a manifest: {finals}"
        return None
    manifest = read_manifest(run_dir)
    if manifest["status"] != STATUS_COMPLETE:
        assert not finals, f"a run marked {manifest['status']} has tables under final names: {finals}"
        if manifest["status"] != STATUS_RUNNING:
            leftovers = sorted(p for p in run_dir.glob("segment_*/*") if p.is_file())
            assert not leftovers, f"a run marked {manifest['status']} left temporary files: {leftovers}"
        return manifest
    statuses: list[str] = []
    for segment in manifest["segments"]:
        folder = run_dir / segment_dir_name(segment["index"])
        names = sorted(p.name for p in folder.iterdir())
        assert names == sorted(s.file_name for s in SCHEMAS), f"{folder} holds {names}"
        for schema in SCHEMAS:
            with open(folder / schema.file_name, encoding="utf-8", newline="") as fh:
                rows = list(csv.reader(fh))
            assert rows and rows[0] == schema.header, f"{folder / schema.file_name}: bad header"
            assert all(len(row) == len(schema.header) for row in rows[1:]), f"{folder / schema.file_name}: ragged"
            if schema is OVERALL:
                assert len(rows) - 1 == segment["frames"], f"{folder}: {len(rows) - 1} rows, {segment['frames']} frames"
                statuses += [row[schema.header.index("status")] for row in rows[1:]]
    assert len(statuses) == manifest["counts"]["frames_analyzed"] > 0
    assert set(statuses) <= set(STATUSES), f"unknown status in {set(statuses)}"
    assert sum(s in (STATUS_OK, STATUS_TIED) for s in statuses) == manifest["counts"]["frames_classified"]
    return manifest
