"""What the minefield and Gymnasium sweeps share: Ray, the cells, the output folders, and
running tasks with retries and progress (the public API is :mod:`tdfalcon.sweep`)."""

from __future__ import annotations

import collections
import numbers
import os
import time
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError(
            "tdfalcon.sweep needs Ray: pip install 'tdfalcon[ray]'"
        ) from e
    return ray


def _deep_copy(value):
    if isinstance(value, Mapping):
        return {k: _deep_copy(v) for k, v in value.items()}
    return value


def _folder_name(cell: str) -> str:
    """A cell name as one folder name: ``%``, path separators and NUL written as ``%XX``
    (and the names ``""``, ``.``, ``..`` in full), so that distinct cells never share a
    folder (``a/b`` is ``a%2Fb``, ``a_b`` stays ``a_b``)."""
    special = {"%", "/", "\\", "\0", os.sep}
    name = "".join(f"%{ord(c):02X}" if c in special else c for c in cell)
    if name in ("", ".", ".."):
        name = "".join(f"%{ord(c):02X}" for c in name) or "%"
    return name


class SweepOutputError(OSError):
    """Writing a sweep's reports failed after every task ran: :attr:`result` holds the
    results (write them elsewhere with ``error.result.write(other_folder)``)."""

    def __init__(self, message: str, result: Any) -> None:
        super().__init__(message)
        self.result = result


def _write_or_keep(result, out, who: str):
    """``result.write(out)``; when that fails, a :class:`SweepOutputError` carrying the
    result, so that nothing computed is lost."""
    try:
        result.write(out)
    except Exception as e:
        raise SweepOutputError(
            f"{who}: writing the reports into {os.fspath(out)} failed ({type(e).__name__}: {e}); "
            "every run finished: the results are in this error's `result` "
            "(error.result.write(another_folder) writes them)", result) from e
    return result


_CONFIG_KEYS = ("preset", "agent", "rules", "minefield", "experiment")


def _cells_of(cells, config_keys: Sequence[str] = _CONFIG_KEYS) -> dict[str, Any]:
    """``{name: config}`` from a dict of cells, a list of configs, or one config (TOML text,
    or a dict whose keys are all among ``config_keys``; so cells may be named like a key,
    ``{"no-rules": ..., "rules": ...}``, as long as one is not)."""
    if isinstance(cells, str):
        return {"cell": cells}
    if isinstance(cells, Mapping):
        if cells and all(k in config_keys for k in cells):
            return {"cell": cells}
        return {str(k): v for k, v in cells.items()}
    cells = list(cells)
    width = len(str(max(len(cells) - 1, 0)))
    return {f"cell{i:0{width}d}": c for i, c in enumerate(cells)}


def _check_out_folders(out, names: Iterable[str], force: bool, who: str) -> None:
    """Before any task runs: ``out`` is (or is made as) a folder this process can write in,
    no cell's folder is a file, and (unless ``force``) none holds anything."""
    if out is None:
        return
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"{who}: out must be a path (str or os.PathLike) or None, got {type(out).__name__}")
    out = os.fspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        raise FileExistsError(f"{who}: the output folder {out} exists and is not a folder; give another out")
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise type(e)(e.errno, f"{who}: cannot make the output folder {out}: {e.strerror}") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise PermissionError(f"{who}: cannot write into the output folder {out}")
    for name in names:
        folder = os.path.join(out, _folder_name(name))
        if os.path.exists(folder) and not os.path.isdir(folder):
            raise FileExistsError(f"{who}: the output folder {folder} of cell {name!r} exists and is not a folder")
        if not force and os.path.isdir(folder) and os.listdir(folder):
            raise FileExistsError(
                f"{who}: the output folder {folder} exists and is not empty; "
                "give force=True to write the reports into it, or another out"
            )


def _check_run_options(who: str, *, force, address, num_cpus, max_retries, progress, before_run) -> None:
    """The options :func:`sweep` and :func:`gym_sweep` share, checked before Ray starts."""
    for name, value in (("force", force), ("progress", progress)):
        if not isinstance(value, bool):
            raise TypeError(f"{who}: {name} must be a bool, got {value!r}")
    if address is not None and not isinstance(address, str):
        raise TypeError(f"{who}: address must be a string or None, got {address!r}")
    for name, value, minimum in (("num_cpus", num_cpus, 1), ("max_retries", max_retries, 0)):
        if value is None and name == "num_cpus":
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise TypeError(f"{who}: {name} must be an integer, got {value!r}")
        if value < minimum:
            raise ValueError(f"{who}: {name} = {value} must be an integer >= {minimum}")
    if before_run is not None and not callable(before_run):
        raise TypeError(f"{who}: before_run must be callable or None, got {before_run!r}")


def _start_ray(address: Optional[str], num_cpus: Optional[int]):
    """Ray, initialised as the sweeps' ``address`` / ``num_cpus`` say unless it already is."""
    ray = _ray()
    if not ray.is_initialized():
        if address is None:
            # "local": a new Ray on this machine, never a cluster that someone else started
            # here (which a bare ray.init() would join).
            ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                     log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    return ray


def _run_tasks(ray, body: Callable, tasks: Mapping[tuple, tuple], *, max_retries: int,
               progress: bool) -> tuple[dict, float]:
    """``body(*args)`` for every ``key: args`` of ``tasks`` as one Ray task (1 CPU each, run
    again up to ``max_retries`` times when its worker dies), and ``({key: result}, seconds
    from the first task submitted to the last result)``. Ctrl-C cancels the tasks not done. ``key[0]`` is the task's cell, for
    the progress bar's count of cells done."""
    remote = ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(body)
    start = time.perf_counter()
    refs = {remote.remote(*args): key for key, args in tasks.items()}
    left_in_cell = collections.Counter(key[0] for key in tasks)
    bar = _progress_bar(len(tasks), len(left_in_cell), progress)
    results: dict[tuple, Any] = {}
    pending = list(refs)
    cells_done = 0
    try:
        while pending:
            # With a timeout, so that Ctrl-C is noticed within a second however long a task runs.
            ready, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            for ref in ready:
                key = refs[ref]
                results[key] = ray.get(ref)
                left_in_cell[key[0]] -= 1
                if left_in_cell[key[0]] == 0:
                    cells_done += 1
                if bar is not None:
                    bar.set_postfix_str(f"cells {cells_done}/{len(left_in_cell)}", refresh=False)
                    bar.update(1)
    except KeyboardInterrupt:
        # Ctrl-C: stop the tasks still running or queued, rather than leave them to the cluster.
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # already finished, or a cluster that refuses: nothing to stop
                pass
        raise
    finally:
        if bar is not None:
            bar.close()
    return results, time.perf_counter() - start


def _progress_bar(total_runs: int, total_cells: int, show: bool):
    if not show:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total_runs, unit="run", desc="sweep", postfix=f"cells 0/{total_cells}")
