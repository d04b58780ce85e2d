"""Restyle every BVH file under a folder: a process pool or a Dask cluster, resumable.

Outputs mirror the input folder layout; an output that already exists is skipped (replaced
with ``overwrite=True``), so an interrupted batch is finished by running it again (outputs are
written atomically, so an existing one is always complete). Ctrl-C or SIGTERM, to the batch or to its whole process
group, cancels the files not begun and stops the running ones, removing their temporary
files. A file that fails is recorded and the batch goes on.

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
>>> len(run_batch(root / "takes", [(ms.StyleTransfer(), proud)], root / "styled", overwrite=True).replaced)
1
"""

from __future__ import annotations

import _thread
import contextlib
import functools
import multiprocessing
import os
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from . import signals
from .errors import InputError, MotionStyleError, OutputError, SettingsError
from .io.bvh import check_precision
from .io.gltf import check_gltf_settings
from .options import check_settings
from .pipeline import transfer_file, transfer_to_gltf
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
    replaced: list[Path] = field(default_factory=list)  # inputs whose existing output was restyled again

    @property
    def return_code(self) -> int:
        """0 if every file succeeded, 2 if some input was bad, 1 if something crashed."""
        if any(not f.user_error for f in self.failed):
            return 1
        return 2 if self.failed else 0


def plan_batch(input_dir: str | os.PathLike[str], output_dir: str | os.PathLike[str],
               suffix: str = ".bvh") -> list[tuple[Path, Path]]:
    """(input, output) pairs for every ``*.bvh`` under ``input_dir``, outputs mirrored under
    ``output_dir`` with ``suffix`` (one of :data:`~motionstyle.options.OUTPUT_SUFFIXES`).

    Raises
    ------
    InputError
        If ``input_dir`` is not a folder.
    OutputError
        If ``output_dir`` is ``input_dir`` (also through a symlink), one is inside the other,
        a folder the outputs need is an existing file, or two inputs would have one output
        (``walk.bvh`` and ``walk.BVH`` as ``.glb``).
    """
    root, out = Path(input_dir), Path(output_dir)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    real_root, real_out = root.resolve(), out.resolve()
    if real_out == real_root:
        raise OutputError(f"{out}: the output folder is the input folder {root}; choose another one "
                          "(the inputs are never overwritten)")
    if real_root in real_out.parents:
        raise OutputError(f"{out}: the output folder is inside the input folder {root} (a later run would "
                          "take the outputs for inputs); choose a folder outside it")
    if real_out in real_root.parents:
        raise OutputError(f"{out}: the output folder holds the input folder {root} (the mirrored outputs "
                          "could land on inputs); choose a folder outside it")
    sources = sorted(p for p in root.rglob("*") if p.suffix.lower() == ".bvh" and p.is_file())
    pairs = [(src, out / src.relative_to(root)) for src in sources]
    if suffix != ".bvh":
        pairs = [(src, dst.with_suffix(suffix)) for src, dst in pairs]
    first: dict[Path, Path] = {}
    for src, dst in pairs:
        if dst.resolve() == src.resolve():
            raise OutputError(f"{dst}: the output folder would overwrite the inputs")
        if first.setdefault(dst, src) != src:
            raise OutputError(f"{dst}: the output of both {first[dst]} and {src}; rename one of them")
    _check_folders({out} | {dst.parent for _, dst in pairs})
    return pairs


def _check_folders(folders: set[Path]) -> None:
    """Each folder exists as a folder or can be created: no file sits where one must be."""
    checked: set[Path] = set()
    for folder in sorted(folders):
        for path in (folder, *folder.parents):
            if path in checked:
                break
            checked.add(path)
            if path.is_dir():
                break
            if path.exists() or path.is_symlink():
                what = "is a file" if path.is_file() else "is not a folder (a broken link?)"
                why = f", so the output folder {folder} cannot be created" if path != folder else (
                    ", not a folder" if path.is_file() else "")
                raise OutputError(f"{path}: {what}{why}")


def restyle_one(source: Path, output: Path, parts: list[tuple[dict, Reference]], *, overwrite: bool = False,
                positions: str = "all", precision: int | str = "input", gltf: dict | None = None,
                timing_from: int | None = None) -> FileResult:
    """Restyle one file (runs in a worker process) with ``(settings, reference)`` parts, as
    :func:`~motionstyle.pipeline.transfer_file` with ``overwrite``, ``positions``, ``precision``
    and ``timing_from``, or for a glTF ``output`` as :func:`~motionstyle.pipeline.transfer_to_gltf`
    with the ``gltf`` keywords (an unsure unit guess is a warning); never raises for a bad input."""
    result = FileResult(source, output)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                output.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise OutputError(f"{output.parent}: cannot create the folder: {exc.strerror or exc}") from None
            transfers = [(StyleTransfer(**params), ref) for params, ref in parts]
            if output.suffix.lower() == ".bvh":
                transfer_file(source, transfers, output, overwrite=overwrite, positions=positions,
                              precision=precision, timing_from=timing_from)
                note = None
            else:
                written = transfer_to_gltf(source, transfers, output, overwrite=overwrite, timing_from=timing_from,
                                           **(gltf or {}))[1]
                note = None if written.sure else written.note
        result.warnings = [str(w.message) for w in caught] + ([note] if note else [])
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
    overwrite: bool = False,
    positions: str = "all",
    precision: int | str = "input",
    suffix: str = ".bvh",
    unit: str | float | None = None,
    up: str | None = None,
    mesh: bool = True,
    timing_from: int | None = None,
) -> BatchReport:
    """Restyle every BVH file under ``input_dir`` into ``output_dir``, as BVH or glTF.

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
    overwrite : bool
        Restyle the files whose output exists too, replacing it (else they are skipped).
    positions : {"all", "root"}
        As in :func:`~motionstyle.pipeline.transfer_file` (BVH outputs only).
    precision : "input", "shortest" or int
        As in :func:`~motionstyle.pipeline.transfer_file` (BVH outputs only).
    suffix : {".bvh", ".glb", ".gltf"}
        The outputs' format: BVH, or glTF as :func:`~motionstyle.pipeline.transfer_to_gltf`
        writes it, with ``unit``, ``up`` (the clips' up axis, by name) and ``mesh`` as
        :func:`~motionstyle.io.gltf.write_gltf` takes them. A unit guess that is unsure is
        reported as the file's warning.
    timing_from : int, optional
        As in :func:`~motionstyle.pipeline.transfer_file`.

    Raises
    ------
    OutputError
        If the output folder is the input folder, or a folder to create is an existing file.
    InputError
        If the Dask scheduler cannot be reached (within a few seconds) or Dask is not installed.
    KeyboardInterrupt
        On Ctrl-C (SIGINT), or whatever the SIGTERM handler raises: the files not begun are
        cancelled at once, the running ones stopped (their temporary files removed), and the
        exception is raised once every worker has stopped. Outputs written before are complete,
        so running the batch again finishes it.
    """
    check_settings({"workers": workers, "positions": positions, "suffix": suffix})  # before any file is read
    gltf = {"unit": unit, "up": up, "mesh": mesh}
    if suffix == ".bvh" and gltf != {"unit": None, "up": None, "mesh": True}:
        raise SettingsError("unit, up and mesh are for glTF outputs (suffix .glb or .gltf)")
    if suffix != ".bvh" and positions != "all":
        raise SettingsError(f"positions={positions!r} is for BVH outputs; glTF places every joint as BVH does")
    check_precision(precision)
    if suffix != ".bvh" and precision != "input":
        raise SettingsError(f"precision={precision!r} is for BVH outputs; glTF stores 32-bit floats")
    check_gltf_settings(unit, up)
    if dask_address is not None:
        _import_distributed()
    task = functools.partial(restyle_one, parts=[(transfer.get_params(), reference) for transfer, reference in parts],
                             overwrite=overwrite, positions=positions, precision=precision,
                             gltf=None if suffix == ".bvh" else gltf,
                             timing_from=timing_from)
    report = BatchReport()
    todo = []
    for src, dst in plan_batch(input_dir, output_dir, suffix):
        if dst.exists() and not overwrite:
            report.skipped.append(src)
            continue
        if dst.exists():
            report.replaced.append(src)
        todo.append((src, dst))
    with _results(todo, task, workers, dask_address) as results:
        for finished, result in enumerate(results, start=1):
            (report.failed if result.error else report.done).append(result)
            if progress is not None:
                progress(finished, len(todo))
    report.done.sort(key=lambda r: r.source)
    report.failed.sort(key=lambda r: r.source)
    return report


DASK_CONNECT_TIMEOUT = 5.0
"""Seconds to wait for the Dask scheduler before giving up."""


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise InputError("running on a Dask cluster needs Dask distributed, which is not installed: "
                         "pip install 'motionstyle[dask]'") from None
    return distributed


Task = Callable[[Path, Path], FileResult]
"""One file's restyling: :func:`restyle_one` with the batch's parts and options (picklable)."""


@contextlib.contextmanager
def _results(todo, task: Task, workers: int, dask_address: str | None) -> Iterator[Iterator[FileResult]]:
    """The files' results as they finish; leaving the block early (an exception, Ctrl-C,
    SIGTERM) cancels the files not begun and stops the running ones before it returns."""
    if dask_address is not None:
        with _dask_results(todo, task, dask_address) as results:
            yield results
    elif workers <= 1 or len(todo) <= 1:  # here: Ctrl-C and SIGTERM interrupt the file being written
        with signals.never_lost():
            yield (task(src, dst) for src, dst in todo)
    else:
        with _pool_results(todo, task, workers) as results:
            yield results


@contextlib.contextmanager
def _dask_results(todo, task: Task, address: str) -> Iterator[Iterator[FileResult]]:
    distributed = _import_distributed()
    try:
        client = distributed.Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except Exception as exc:  # OSError (timeout, refused), ValueError (bad address), or a server that is not Dask's
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"cannot reach the Dask scheduler at {address}: {reason}") from None
    with client:
        futures = [client.submit(task, src, dst, pure=False) for src, dst in todo]
        try:
            yield (future.result() for future in distributed.as_completed(futures))
        except BaseException:
            with contextlib.suppress(Exception):  # files not begun are dropped; running ones finish (atomically)
                client.cancel(futures)
            raise


@contextlib.contextmanager
def _pool_results(todo, task: Task, workers: int) -> Iterator[Iterator[FileResult]]:
    """Results from a pool of spawned processes that stop cleanly on Ctrl-C and SIGTERM, sent
    to this process only (the workers are told through ``stop``) or to the whole process
    group (each worker stops its file itself)."""
    # spawn, not fork: forking a process that runs threads (the progress display's, numba's) can deadlock
    context = multiprocessing.get_context("spawn")
    stop = context.Event()  # before the workers: it starts multiprocessing's resource tracker
    handled = [signal.getsignal(s) is not signal.SIG_IGN for s in signals.STOP_SIGNALS]
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=context,
                               initializer=_start_worker, initargs=(stop, os.getpid(), handled))
    try:
        with signals.ignored_by_children():  # the workers start ignoring them, until their handlers are set
            futures = [pool.submit(_pool_task, task, src, dst) for src, dst in todo[:workers]]
        futures += [pool.submit(_pool_task, task, src, dst) for src, dst in todo[workers:]]
        yield _pool_outcomes(futures)
    except BaseException:
        stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)


def _pool_outcomes(futures) -> Iterator[FileResult]:
    for future in as_completed(futures):
        try:
            yield future.result()
        except _Stopped as exc:  # a worker was sent the signal on its own: stop the batch as if we were
            if callable(signal.getsignal(exc.signum)) and threading.current_thread() is threading.main_thread():
                signal.raise_signal(exc.signum)  # this process's handler: KeyboardInterrupt, the CLI's SIGTERM
            raise KeyboardInterrupt from None


class _Stopped(BaseException):
    """A worker's file was stopped by a signal (its temporary file removed)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class _Worker:
    """A worker process's state: stopping once a signal came (0: none); busy while restyling."""

    stopping = 0
    busy = False
    orphaned = False


def _start_worker(stop, parent: int, handled: list[bool]) -> None:
    """Pool initializer: SIGINT and SIGTERM (unless the batch ignores them) stop the file
    being restyled and every later one; so does ``stop`` being set, or the batch process dying."""
    stopping = [s for s, on in zip(signals.STOP_SIGNALS, handled) if on]
    signals.install(_on_signal, stopping, over_ignored=True)  # ignored while the worker started
    sys.unraisablehook = _unraisable_in_worker(sys.unraisablehook)
    threading.Thread(target=_watch, args=(stop, parent, stopping), daemon=True).start()
    signals.unblock_stop_signals()  # started while the batch held them (see signals.ignored_by_children)


def _on_signal(signum: int, frame: object) -> None:
    _Worker.stopping = _Worker.stopping or signum
    if _Worker.busy:  # raised once: the file unwinds (atomic_write removes its temporary file)
        _Worker.busy = False
        raise _Stopped(signum)


def _unraisable_in_worker(previous: Callable) -> Callable:
    def hook(report) -> None:
        if isinstance(report.exc_value, _Stopped):  # raised where it could not propagate: raise it again soon
            _Worker.busy = True
            signals.redeliver(report.exc_value.signum)
        else:
            previous(report)

    return hook


def _watch(stop, parent: int, stopping: list[signal.Signals]) -> None:
    while not stop.wait(0.5):
        if os.getppid() != parent:  # the batch was killed (SIGKILL): do not outlive it
            _Worker.orphaned = True
            break
    _Worker.stopping = _Worker.stopping or signal.SIGTERM
    if _Worker.busy and stopping:
        _thread.interrupt_main(stopping[-1])  # runs _on_signal in the main thread
    elif _Worker.orphaned and not _Worker.busy:
        os._exit(1)


def _pool_task(task: Task, source: Path, output: Path) -> FileResult:
    try:
        _Worker.busy = True
        if _Worker.stopping:
            raise _Stopped(_Worker.stopping)
        return task(source, output)
    finally:
        _Worker.busy = False
        if _Worker.orphaned:
            os._exit(1)
