"""Restyle every BVH file under a folder: a process pool or a Dask cluster, resumable.

Outputs mirror the input folder layout; an output that already exists is skipped, so an
interrupted batch is finished by running it again (outputs are written atomically, so an
existing one is always complete). A file that fails is recorded and the batch goes on.

Examples
--------
>>> import motionstyle as ms, tempfile, pathlib
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> (root / "takes" / "day1").mkdir(parents=True)
>>> ms.write_bvh(ms.demo_walk(), root / "takes" / "day1" / "walk.bvh")
>>> _ = (root / "takes" / "notes.txt").write_text("not a clip")
>>> [(src.relative_to(root).as_posix(), dst.relative_to(root).as_posix())
...  for src, dst in plan_batch(root / "takes", root / "styled")]
[('takes/day1/walk.bvh', 'styled/day1/walk.bvh')]
>>> _, proud = ms.demo_clips()
>>> report = run_batch(root / "takes", [(ms.StyleTransfer(), proud)], root / "styled")
>>> len(report.done), len(report.skipped), report.return_code
(1, 0, 0)
>>> len(run_batch(root / "takes", [(ms.StyleTransfer(), proud)], root / "styled").skipped)  # run again: done
1
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import traceback
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError, MotionStyleError, OutputError
from .pipeline import transfer_file
from .transfer import Reference, StyleTransfer


@dataclass
class FileResult:
    """The outcome for one input file."""

    source: Path
    output: Path
    error: str | None = None
    user_error: bool = True  # False: an unexpected exception (a bug), with its traceback
    warnings: list[str] = field(default_factory=list)


@dataclass
class BatchReport:
    """Counts and per-file outcomes of a batch (like black's Report)."""

    done: list[FileResult] = field(default_factory=list)
    skipped: list[Path] = field(default_factory=list)
    failed: list[FileResult] = field(default_factory=list)

    @property
    def return_code(self) -> int:
        """0 if every file succeeded, 2 if some input was bad, 1 if something crashed."""
        if any(not f.user_error for f in self.failed):
            return 1
        return 2 if self.failed else 0


def plan_batch(input_dir: str | os.PathLike[str], output_dir: str | os.PathLike[str]) -> list[tuple[Path, Path]]:
    """(input, output) pairs for every ``*.bvh`` under ``input_dir``, outputs mirrored under ``output_dir``."""
    root, out = Path(input_dir), Path(output_dir)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    sources = sorted(p for p in root.rglob("*") if p.suffix.lower() == ".bvh" and p.is_file())
    # an output folder inside the input folder: its files are outputs, never inputs
    pairs = [(src, out / src.relative_to(root)) for src in sources if out.resolve() not in src.resolve().parents]
    for src, dst in pairs:
        if dst.resolve() == src.resolve():
            raise OutputError(f"{dst}: the output folder would overwrite the inputs")
    return pairs


def restyle_one(source: Path, output: Path, parts: list[tuple[dict, Reference]]) -> FileResult:
    """Restyle one file (runs in a worker process) with ``(settings, reference)`` parts;
    never raises for a bad input."""
    result = FileResult(source, output)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            output.parent.mkdir(parents=True, exist_ok=True)
            transfer_file(source, [(StyleTransfer(**params), ref) for params, ref in parts], output)
        result.warnings = [str(w.message) for w in caught]
    except MotionStyleError as exc:
        result.error = str(exc)
    except Exception:  # a bug: keep the batch going, report it with its traceback
        result.error = traceback.format_exc()
        result.user_error = False
    return result


def run_batch(
    input_dir: str | os.PathLike[str],
    parts: list[tuple[StyleTransfer, Reference]],
    output_dir: str | os.PathLike[str],
    *,
    workers: int = 1,
    dask_address: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> BatchReport:
    """Restyle every BVH file under ``input_dir`` into ``output_dir``.

    Parameters
    ----------
    parts : list of (StyleTransfer, reference)
        As in :func:`~motionstyle.pipeline.transfer_file`; each file is fitted anew.
    workers : int
        Processes for a local run (1: in this process).
    dask_address : str, optional
        Scheduler address of a Dask distributed cluster to run the files on instead; the
        workers must see the same file system. Results are byte-identical to a local run.
    progress : callable, optional
        ``progress(files_finished, files_to_do)``.
    """
    settings = [(transfer.get_params(), reference) for transfer, reference in parts]
    report = BatchReport()
    todo = []
    for src, dst in plan_batch(input_dir, output_dir):
        if dst.exists():
            report.skipped.append(src)
        else:
            todo.append((src, dst))
    for finished, result in enumerate(_execute(todo, settings, workers, dask_address), start=1):
        (report.failed if result.error else report.done).append(result)
        if progress is not None:
            progress(finished, len(todo))
    report.done.sort(key=lambda r: r.source)
    report.failed.sort(key=lambda r: r.source)
    return report


def _execute(todo, parts, workers, dask_address):
    if dask_address is not None:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(dask_address) as client:
            futures = [client.submit(restyle_one, src, dst, parts, pure=False) for src, dst in todo]
            for future in dask_completed(futures):
                yield future.result()
    elif workers <= 1 or len(todo) <= 1:
        for src, dst in todo:
            yield restyle_one(src, dst, parts)
    else:
        # spawn, not fork: polars' thread pool does not survive a fork; one polars thread per
        # worker process, since the processes already use every core
        with _environment(POLARS_MAX_THREADS="1"), ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            futures = [pool.submit(restyle_one, src, dst, parts) for src, dst in todo]
            for future in as_completed(futures):
                yield future.result()


@contextlib.contextmanager
def _environment(**values: str):
    """Set environment variables for processes started inside the block."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
