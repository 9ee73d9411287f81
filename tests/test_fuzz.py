"""Bounded fuzzing of ``pgv analyze`` (design §13): mutated small videos never crash, hang or end falsely complete.

A fixed seed mutates a tiny clip (recorded with its index last, and with it first) a few hundred times: bit flips,
truncation, inserted junk, deleted or zeroed ranges, damage to the index and to box sizes. Each copy is analyzed
in a worker process (the command run in process with :class:`typer.testing.CliRunner`, file descriptor 2 captured
too) under a per-case timeout: a case that takes too long is killed and reported as a hang, a worker that dies as a
crash. Every case must exit 0 (silently, under ``--quiet``) or 1 with one ``pgv: error:`` line, and leave a run
folder that :func:`corpus.check_run_folder` accepts: never ``complete`` unless every table is there and parses.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path

import numpy as np
import pytest
from corpus import check_run_folder, faststart, reef_frames, write_video
from typer.testing import CliRunner

from pgv.cli.app import app
from pgv.reports.manifest import STATUS_COMPLETE, STATUS_FAILED

SEED = 20_240_913
CASES = 300
WORKERS = 2
#: A case runs in well under a second; this only has to catch a hang on a loaded machine.
CASE_TIMEOUT_S = 30.0
#: Time a worker process may take to start (import pgv).
BOOT_TIMEOUT_S = 60.0
#: The whole test stops (and fails) past this, whatever happens.
BUDGET_S = 300.0

Mutation = Callable[[bytes, np.random.Generator], bytes]


def _flip_bits(data: bytes, rng: np.random.Generator) -> bytes:
    out = bytearray(data)
    for pos in rng.integers(0, len(out), rng.integers(1, 17)):
        out[pos] ^= 1 << int(rng.integers(8))
    return bytes(out)


def _truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: rng.integers(1, len(data))]


def _insert_junk(data: bytes, rng: np.random.Generator) -> bytes:
    pos = int(rng.integers(len(data)))
    return data[:pos] + rng.bytes(int(rng.integers(1, 257))) + data[pos:]


def _delete_range(data: bytes, rng: np.random.Generator) -> bytes:
    pos = int(rng.integers(len(data)))
    return data[:pos] + data[pos + int(rng.integers(1, 513)) :]


def _zero_range(data: bytes, rng: np.random.Generator) -> bytes:
    pos, n = int(rng.integers(len(data))), int(rng.integers(1, 513))
    return data[:pos] + bytes(len(data[pos : pos + n])) + data[pos + n :]


def _damage_index(data: bytes, rng: np.random.Generator) -> bytes:
    """Random bytes over a few places in the ``moov`` box (frame sizes, offsets, counts, dimensions)."""
    start = data.find(b"moov") - 4
    out = bytearray(data)
    for pos in rng.integers(start, len(out) if start > len(out) // 2 else start + 1500, rng.integers(1, 9)):
        out[pos] = int(rng.integers(256))
    return bytes(out)


def _damage_box_size(data: bytes, rng: np.random.Generator) -> bytes:
    """A random 32-bit size for one of the boxes (the 4 bytes before a known box type)."""
    kinds = [b"ftyp", b"mdat", b"moov", b"trak", b"mdia", b"minf", b"stbl", b"stsd", b"stsz", b"stco", b"stts"]
    pos = data.find(kinds[int(rng.integers(len(kinds)))]) - 4
    if pos < 0:
        return _flip_bits(data, rng)
    return data[:pos] + int(rng.integers(0, 2**32)).to_bytes(4, "big") + data[pos + 4 :]


MUTATIONS: dict[str, Mutation] = {
    "flip": _flip_bits,
    "truncate": _truncate,
    "junk": _insert_junk,
    "delete": _delete_range,
    "zero": _zero_range,
    "index": _damage_index,
    "boxsize": _damage_box_size,
}


@dataclass(frozen=True)
class Case:
    """One mutated video and where its run goes."""

    name: str
    video: Path
    run: Path


def _serve(conn: Connection) -> None:
    """Worker process: analyze each ``(video, run)`` received; send back exit code, stderr and any escaped error."""
    runner = CliRunner()
    conn.send("ready")  # imports done: case timeouts start from here
    while (job := conn.recv()) is not None:
        video, run = job
        with tempfile.TemporaryFile() as native:
            saved = os.dup(2)
            os.dup2(native.fileno(), 2)
            try:
                result = runner.invoke(app, ["analyze", video, "--out", run, "--quiet"])
            finally:
                os.dup2(saved, 2)
                os.close(saved)
            native.seek(0)
            err = result.stderr + native.read().decode("utf-8", "replace")
        escaped = None if isinstance(result.exception, SystemExit | None) else repr(result.exception)
        conn.send((result.exit_code, err, escaped))


class _Worker:
    """A worker process and the case it is on."""

    def __init__(self, ctx: multiprocessing.context.SpawnContext) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_serve, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.case: Case | None = None
        self.deadline = 0.0
        self.ready = False

    def start(self, case: Case) -> None:
        """Hand ``case`` to the worker, once it has started; it has ``CASE_TIMEOUT_S`` to answer."""
        if not self.ready:
            assert self.conn.poll(BOOT_TIMEOUT_S) and self.conn.recv() == "ready", "a fuzz worker did not start"
            self.ready = True
        self.case, self.deadline = case, time.monotonic() + CASE_TIMEOUT_S
        self.conn.send((str(case.video), str(case.run)))

    def stop(self) -> None:
        """Ask the worker to exit; kill it if it does not (it may be stuck on a case, or already dead)."""
        with contextlib.suppress(OSError):
            self.conn.send(None)
        self.process.join(timeout=1.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def run_cases(cases: list[Case]) -> dict[str, tuple[int, str, str | None] | str]:
    """Analyze every case on ``WORKERS`` processes: ``(exit code, stderr, escaped error)`` or ``"hang"``/``"crash"``."""
    ctx = multiprocessing.get_context("spawn")
    workers = [_Worker(ctx) for _ in range(WORKERS)]
    todo, results = list(reversed(cases)), {}
    deadline = time.monotonic() + BUDGET_S
    try:
        while todo or any(w.case for w in workers):
            assert time.monotonic() < deadline, f"fuzzing took over {BUDGET_S} s ({len(results)} cases done)"
            for w in workers:
                if w.case is None and todo:
                    w.start(todo.pop())
            busy = [w for w in workers if w.case is not None]
            ready = wait([w.conn for w in busy], timeout=min(w.deadline for w in busy) - time.monotonic())
            for i, w in enumerate(workers):
                if w.case is None or (w.conn not in ready and time.monotonic() < w.deadline):
                    continue
                try:
                    results[w.case.name] = w.conn.recv() if w.conn in ready else "hang"
                    healthy = w.conn in ready
                except EOFError:
                    results[w.case.name], healthy = "crash", False
                w.case = None
                if not healthy:
                    w.stop()
                    workers[i] = _Worker(ctx)
    finally:
        for w in workers:
            w.stop()
    return results


def problems(case: Case, outcome: tuple[int, str, str | None] | str) -> list[str]:
    """What is wrong with one case's outcome (empty if nothing)."""
    if isinstance(outcome, str):
        return [outcome]
    code, err, escaped = outcome
    found = [f"escaped {escaped}"] if escaped else []
    if code not in (0, 1):
        found.append(f"exit {code}")
    if "Traceback" in err:
        found.append("traceback")
    lines = err.splitlines()
    if code == 0 and lines:
        found.append(f"exit 0 but stderr {lines}")
    if code == 1 and (len(lines) != 1 or not lines[0].startswith("pgv: error: ")):
        found.append(f"exit 1 but stderr {lines}")
    try:
        manifest = check_run_folder(case.run)
    except AssertionError as exc:
        return [*found, f"run folder: {exc}"]
    status = None if manifest is None else manifest["status"]
    if (code, status) not in ((0, STATUS_COMPLETE), (1, None), (1, STATUS_FAILED)):
        found.append(f"exit {code} with the run {status or 'absent'}")
    return found


@pytest.mark.slow
def test_mutated_videos_never_crash_hang_or_leave_a_false_complete(tmp_path):
    recorded = write_video(tmp_path / "base.mp4", reef_frames(8, 64, 48, noise=3.0)).read_bytes()
    bases = {"recorded": recorded, "indexed": faststart(recorded)}
    rng = np.random.default_rng(SEED)
    cases = []
    for i in range(CASES):
        layout = "recorded" if i % 2 else "indexed"
        kind = list(MUTATIONS)[int(rng.integers(len(MUTATIONS)))]
        name = f"{i:03d}_{layout}_{kind}"
        video = tmp_path / f"{name}.mp4"
        video.write_bytes(MUTATIONS[kind](bases[layout], rng))
        cases.append(Case(name, video, tmp_path / "runs" / name))
    results = run_cases(cases)
    failures = {c.name: found for c in cases if (found := problems(c, results[c.name]))}
    assert not failures, f"{len(failures)} of {CASES} cases failed (files in {tmp_path}): " + "; ".join(
        f"{name}: {', '.join(found)}" for name, found in list(failures.items())[:10]
    )
    codes = [results[c.name][0] for c in cases]
    assert codes.count(0) > CASES // 10 and codes.count(1) > CASES // 10  # both paths were exercised
