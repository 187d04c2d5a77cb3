"""Results of many runs: every finished run folder under a root, read with pyarrow.

A run folder is finished when it holds summary.json (written last, see
:mod:`sgim.experiments.run`), metrics.parquet and episodes.parquet; one whose
files are damaged is left out with a warning naming the file.  Runs are grouped by (env, algorithm, variant,
episodes), the variant being the parameters given with ``--set`` or a
sweep's grid (config.toml's ``[overrides]``, as ``key=value,...``).  The
final error of a group in a space is the mean over its seeds of each run's
test error at its last episode, with the standard error of the mean

    sem = std(errors, ddof=1) / sqrt(n)        (undefined, shown as "-", for n = 1)
"""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow.parquet as pq


@dataclass
class RunInfo:
    """One finished run folder."""

    path: Path
    rel: str
    env: str
    algorithm: str
    seed: int
    episodes: int
    variant: str
    summary: dict

    @property
    def group(self) -> tuple[str, str, str, int]:
        return self.env, self.algorithm, self.variant, self.episodes

    @property
    def label(self) -> str:
        """The algorithm, with its variant when it has one (the name used in figures)."""
        return f"{self.algorithm} [{self.variant}]" if self.variant else self.algorithm


def variant_label(overrides: dict) -> str:
    """``key=value,key=value`` in the given order, values as TOML literals (the sweep's folder names)."""
    from ..config import to_toml

    def literal(value) -> str:
        text = to_toml({"v": {"v": value}}).splitlines()[1][len("v = "):]
        return text.strip('"').replace(", ", ",").replace("/", "_").replace(" ", "_")

    return ",".join(f"{k}={literal(v)}" for k, v in overrides.items())


FINISHED = ("summary.json", "metrics.parquet", "episodes.parquet")
"""The files of a finished run folder (summary.json is written last)."""


def is_finished(folder: str | Path) -> bool:
    """True when the run folder holds every output of a finished run (:data:`FINISHED`)."""
    return all((Path(folder) / name).is_file() for name in FINISHED)


def read_parquet(path: str | Path, columns: list[str] | None = None):
    """A Parquet file as a pyarrow Table; DamagedFileError naming the file when it is not Parquet (or lacks
    ``columns``)."""
    import pyarrow as pa

    from ..files import DamagedFileError, read_bytes

    try:
        return pq.read_table(pa.BufferReader(read_bytes(path)), columns=columns)
    except (pa.ArrowException, OSError, KeyError) as e:
        raise DamagedFileError(f"{path} is not a readable Parquet file ({str(e).splitlines()[0][:80]})") from None


def _check_parquet(path: Path, columns: tuple[str, ...]) -> None:
    import pyarrow as pa

    from ..files import DamagedFileError

    if not path.is_file():                     # a FIFO would block the read
        raise DamagedFileError(f"{path} is not a regular file")
    try:
        names = pq.read_schema(path).names
    except (pa.ArrowException, OSError) as e:
        raise DamagedFileError(f"{path} is not a readable Parquet file ({str(e).splitlines()[0][:80]})") from None
    missing = [c for c in columns if c not in names]
    if missing:
        raise DamagedFileError(f"{path} has no column {missing[0]!r}")


def _check_summary(path: Path, summary: dict) -> None:
    """DamagedFileError naming ``path`` when the summary lacks the run's episode count or holds a value of the
    wrong type where the tables read one (numbers, and objects of numbers)."""
    from ..files import DamagedFileError

    def number(x) -> bool:
        return isinstance(x, (int, float)) and not isinstance(x, bool)

    if not number(summary.get("episodes")):
        raise DamagedFileError(f"{path}: episodes is missing or not a number")
    for key in ("episodes_per_s", "train_time_s", "wall_time_s"):
        if summary.get(key) is not None and not number(summary[key]):
            raise DamagedFileError(f"{path}: {key} is not a number")
    for key in ("final_error", "test_sequence_length"):
        value = summary.get(key, {})
        if not isinstance(value, dict) or not all(v is None or number(v) for v in value.values()):
            raise DamagedFileError(f"{path}: {key} is not an object of numbers")
    h = summary.get("hierarchy", {})
    if not isinstance(h, dict) or not all(isinstance(u, dict) and all(number(v) for v in u.values()) for u in h.values()):
        raise DamagedFileError(f"{path}: hierarchy is not an object of objects of numbers")


def read_summary(folder: Path) -> dict:
    """A finished run folder's summary.json, checked, and its goal_distances.parquet (when it has one) checked
    too; DamagedFileError naming the file that is not what a run writes."""
    from ..files import read_json_object

    summary = read_json_object(folder / "summary.json")
    _check_summary(folder / "summary.json", summary)
    if (folder / "goal_distances.parquet").exists():
        _check_parquet(folder / "goal_distances.parquet", ("episode", "space", "error_raw"))
    return summary


def read_run(folder: Path, root: Path) -> RunInfo:
    """The finished run folder ``folder`` (under ``root``); DamagedFileError naming a file that is not what a
    run writes (config.toml, summary.json, metrics.parquet, episodes.parquet)."""
    from ..files import DamagedFileError, read_toml

    cfg = read_toml(folder / "config.toml")
    run = cfg.get("run")
    if not isinstance(run, dict) or not isinstance(cfg.get("overrides", {}), dict):
        raise DamagedFileError(f"{folder / 'config.toml'} has no [run] table")
    for key, kind in (("env", str), ("algorithm", str), ("seed", int), ("episodes", int)):
        if not isinstance(run.get(key), kind) or isinstance(run.get(key), bool):
            raise DamagedFileError(f"{folder / 'config.toml'}: run.{key} is missing or of the wrong type")
    summary = read_summary(folder)
    _check_parquet(folder / "metrics.parquet", ("episode", "space", "error"))
    _check_parquet(folder / "episodes.parquet", ("episode", "task", "strategy", "teacher"))
    return RunInfo(folder, str(folder.relative_to(root)) if folder != root else ".", run["env"], run["algorithm"],
                   run["seed"], run["episodes"], variant_label(cfg.get("overrides", {})), summary)


def find_runs(root: str | Path, notify: Callable[[str], None] | None = None) -> tuple[list[RunInfo], list[Path]]:
    """Finished runs under ``root`` (sorted by path) and the unfinished run folders (config.toml, not every
    output).  A finished folder with a damaged file is left out and reported by ``notify`` in one line
    naming the file (default: a warning line on stderr)."""
    from ..files import DamagedFileError

    root = Path(root)
    notify = notify or (lambda m: print(f"warning: {m}", file=sys.stderr))
    runs, unfinished = [], []
    for config in sorted(root.rglob("config.toml"), key=_natural):
        folder = config.parent
        if "report" in folder.relative_to(root).parts:
            continue
        if not is_finished(folder):
            unfinished.append(folder)
            continue
        try:
            runs.append(read_run(folder, root))
        except DamagedFileError as e:
            notify(f"skipped the run {folder}: {e}")
    return runs, unfinished


def _natural(path: Path) -> list:
    """Sort key where digit runs compare as numbers (seed-2 before seed-10, =50 before =100)."""
    return [(0, int(t), "") if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", str(path))]


def metrics(run: RunInfo):
    """The run's metrics.parquet as a pyarrow Table."""
    return read_parquet(run.path / "metrics.parquet", columns=["episode", "space", "error"])


def records(runs: list[RunInfo], curves: bool = False, success: dict[str, float] | None = None) -> list[dict]:
    """One record per run and space at its final evaluation (every evaluation with ``curves``); with
    ``success`` {space: raw threshold}, each record of those spaces has ``success``: the share of its test
    goals reached within the threshold (goal_distances.parquet; None for a run without that file)."""
    out = []
    for run in runs:
        table = metrics(run)
        episode = np.asarray(table.column("episode"))
        keep = np.ones(len(episode), bool) if curves else episode == episode.max()
        spaces = table.column("space").to_pylist()
        errors = np.asarray(table.column("error"))
        shares = _success(run, success) if success else {}
        for i in np.flatnonzero(keep):
            rec = {"env": run.env, "algorithm": run.algorithm, "variant": run.variant, "seed": run.seed,
                   "space": spaces[i], "episode": int(episode[i]), "error": _finite(errors[i]), "run": run.rel}
            if success and spaces[i] in success:
                share = shares.get((int(episode[i]), spaces[i]))
                rec["success"] = None if share is None else _finite(share)
            out.append(rec)
    return out


def _success(run: RunInfo, thresholds: dict[str, float]) -> dict[tuple, float]:
    """{(episode, space): share of the test goals within the space's raw threshold} of one run."""
    path = run.path / "goal_distances.parquet"
    if not path.is_file():
        return {}
    table = read_parquet(path, columns=["episode", "space", "error_raw"])
    episode = np.asarray(table.column("episode"))
    space = np.asarray(table.column("space").to_pylist(), dtype=object)
    raw = np.asarray(table.column("error_raw"), float)
    out = {}
    for k, t in thresholds.items():
        for e in np.unique(episode[space == k]):
            rows = (episode == e) & (space == k)
            out[(int(e), k)] = float((raw[rows] <= t).mean())
    return out


def _finite(x) -> float | None:
    """A float, or None where it is not finite (JSON has no NaN: null)."""
    x = float(x)
    return x if math.isfinite(x) else None


def sem(values) -> float:
    x = np.asarray(values, dtype=float)
    return float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")


def aggregate(runs: list[RunInfo], success: dict[str, float] | None = None) -> list[dict]:
    """Per (env, algorithm, variant, episodes) and space: seeds, mean and sem of the final error, episodes/s; with
    ``success`` (see :func:`records`), the mean success share of those spaces over the seeds that have one."""
    finals = records(runs, success=success)
    groups: dict[tuple, list[RunInfo]] = {}
    for run in runs:
        groups.setdefault(run.group, []).append(run)
    rows = []
    for key, members in groups.items():
        rels = {m.rel for m in members}
        mine = [r for r in finals if r["run"] in rels]
        speeds = [m.summary.get("episodes_per_s") for m in members if m.summary.get("episodes_per_s") is not None]
        for space in dict.fromkeys(r["space"] for r in mine):
            errors = [math.nan if r["error"] is None else r["error"] for r in mine if r["space"] == space]
            rows.append({"env": key[0], "algorithm": key[1], "variant": key[2], "episodes": key[3], "space": space,
                         "seeds": len(errors), "mean": float(np.mean(errors)), "sem": sem(errors),
                         "episodes_per_s": float(np.mean(speeds)) if speeds else float("nan")})
            if success:
                shares = [r["success"] for r in mine if r["space"] == space and r.get("success") is not None]
                rows[-1]["success"] = float(np.mean(shares)) if shares else float("nan")
    return rows


def format_table(rows: list[dict]) -> str:
    """The aggregate as aligned text columns."""
    head = ["env", "algorithm", "variant", "episodes", "space", "seeds", "final error (mean +- sem)", "episodes/s"]
    body = [[r["env"], r["algorithm"], r["variant"] or "-", str(r["episodes"]), r["space"], str(r["seeds"]),
             f"{r['mean']:.4f} +- " + ("-" if math.isnan(r["sem"]) else f"{r['sem']:.4f}"),
             "-" if math.isnan(r["episodes_per_s"]) else f"{r['episodes_per_s']:.1f}"] for r in rows]
    if any("success" in r for r in rows):
        head.append("success share")
        for line, r in zip(body, rows):
            line.append("-" if math.isnan(r.get("success", math.nan)) else f"{r['success']:.2f}")
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    return "\n".join("  ".join(x.ljust(w) for x, w in zip(line, widths)).rstrip() for line in [head, *body])
