"""``hic sweep CONFIG --grid NODE.PARAM[i]=START:STOP:N ...``: the stability analysis over a grid, on Ray.

Each grid point is the config with those parameters set (``-p`` as ``hic stability`` takes them),
analysed like ``hic stability --quick`` (local spectral radius at the start, the nonlinear run):
one Ray task per point (``--address`` a cluster, else a local Ray with ``--workers`` CPUs). Rows are
appended to a CSV as they finish, so a killed sweep restarts where it stopped (points already in
the file are not run again), and the table is the same whatever the number of workers (each point
is computed alone, deterministically; the file is written sorted by point). A PNG heat map of
the verdict (or ``--metric``) over the first two grid axes marks the config's own point.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import logging
import math
import pathlib
import sys
import time
from typing import Any

import numpy as np

from hic_common.errors import ConfigError, HicError
from hic_tools.supervisor.config_check import config_file

__all__ = ["Axis", "parse_axis", "grid_points", "evaluate", "run_sweep", "plot_map", "register"]

COLUMNS = ("stable", "locally_stable", "spectral_radius", "runaway_time", "runaway_reason", "settling_time",
           "max_tracking_error", "max_law_condition", "guard_acted_at", "tank_acted_at")


class Axis:
    """One grid axis: ``NODE.PARAM`` (element ``index`` of an array parameter, or the whole value) over
    ``values``; or the categorical W axis (``nullspace_weights`` choices by label)."""

    def __init__(self, node: str, param: str, index: int | None, values: list[Any]) -> None:
        self.node, self.param, self.index, self.values = node, param, index, values

    @property
    def name(self) -> str:
        return f"{self.node}.{self.param}" + ("" if self.index is None else f"[{self.index}]")


def parse_axis(text: str) -> Axis:
    """``NODE.PARAM[i]=START:STOP:N`` (N values from START to STOP, both included) or ``NODE.PARAM=a,b,c``."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise ConfigError("--grid", f"takes NODE.PARAM[i]=START:STOP:N, got '{text}'")
    lhs, rhs = text.split("=", 1)
    node, param = lhs.split(".", 1)
    index = None
    if param.endswith("]") and "[" in param:
        param, idx = param[:-1].split("[", 1)
        try:
            index = int(idx)
        except ValueError:
            raise ConfigError("--grid", f"'{text}': the index in [] must be an integer") from None
    if rhs.count(":") == 2:
        try:
            start, stop, n = float(rhs.split(":")[0]), float(rhs.split(":")[1]), int(rhs.split(":")[2])
        except ValueError:
            raise ConfigError("--grid", f"'{text}': START:STOP:N takes two numbers and a count") from None
        if n < 1:
            raise ConfigError("--grid", f"'{text}': N must be at least 1")
        values: list[Any] = [float(x) for x in np.linspace(start, stop, n)]
    else:
        values = [float(x) for x in rhs.split(",")]
    return Axis(node.strip("/"), param, index, values)


def _base_value(scn, axis: Axis) -> Any:
    """The configured value of an axis' parameter (the default when the config does not set it)."""
    if axis.node.endswith("hic_sim"):
        if axis.param == "initial_positions":
            return [float(x) for x in scn.q0]
        return getattr(scn.sim, axis.param)
    if axis.node.endswith("hic_controller"):
        from hic_controller.parameters import SCHEMA, default_gains, sizes_of

        robot = scn.robot()
        values = SCHEMA.validate(scn.controller_values, sizes_of(robot), default_gains(robot.name, robot.dim, robot.nv))
        return getattr(values, axis.param)
    raise ConfigError("--grid", f"{axis.name}: only hic_sim and hic_controller parameters can be swept")


def grid_points(scn, axes: list[Axis], w_choices: list[str] | None) -> list[dict[str, Any]]:
    """Every grid point: {axis name: value, ..., ("W": label)} in a fixed order (the table's)."""
    names = [a.name for a in axes] + (["W"] if w_choices else [])
    values = [a.values for a in axes] + ([w_choices] if w_choices else [])
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*values)]


def point_params(scn, axes: list[Axis], point: dict[str, Any]) -> list[str]:
    """The ``-p`` items that make a grid point of the config."""
    values: dict[tuple[str, str], Any] = {}  # several axes may set elements of one array parameter
    for a in axes:
        v = point[a.name]
        key = (a.node, a.param)
        if a.index is not None:
            base = list(values.get(key) or _base_value(scn, a))
            if not 0 <= a.index < len(base):
                raise ConfigError("--grid", f"{a.name}: index out of range ({len(base)} values)")
            base[a.index] = v
            v = base
        values[key] = v
    return [f"{node}.{param}:={json.dumps(v)}" for (node, param), v in values.items()]


def evaluate(config: str, params: list[str], w_label: str | None, duration: float | None,
             tolerance: float) -> dict[str, Any]:
    """One grid point's analysis (a Ray task's body; also callable without Ray)."""
    from hic_tools.analysis.scenario import Scenario
    from hic_tools.analysis.stability import local, nonlinear, w_choices

    try:
        scn = Scenario.from_config(config, params)
        if w_label is not None:
            scn = scn.with_params(**w_choices(scn)[w_label])
        lo = local(scn)
        n = nonlinear(scn, duration, tolerance)
    except HicError as exc:
        return {"stable": False, "locally_stable": False, "spectral_radius": math.nan, "runaway_time": 0.0,
                "runaway_reason": f"not analysable: {exc}", "settling_time": None, "max_tracking_error": math.nan,
                "max_law_condition": math.nan, "guard_acted_at": None, "tank_acted_at": None}
    return {"stable": n.stable, "locally_stable": lo.locally_stable, "spectral_radius": lo.spectral_radius,
            "runaway_time": n.runaway_time, "runaway_reason": n.runaway_reason, "settling_time": n.settling_time,
            "max_tracking_error": n.max_tracking_error, "max_law_condition": n.max_law_condition,
            "guard_acted_at": n.guard_acted_at, "tank_acted_at": n.tank_acted_at}


def _key(point: dict[str, Any]) -> str:
    return json.dumps(point, sort_keys=True)


def _read(path: pathlib.Path) -> dict[str, dict[str, str]]:
    if not path.exists():
        return {}
    with path.open(newline="") as f:
        return {row["point_key"]: row for row in csv.DictReader(f) if row.get("point_key")}


def run_sweep(config: str, axes: list[Axis], out: pathlib.Path, params: list[str] | None = None,
              w_labels: list[str] | None = None, duration: float | None = None, tolerance: float = 0.01,
              address: str | None = None, workers: int | None = None, progress: bool = True) -> list[dict[str, Any]]:
    """Run (or resume) the sweep into ``out`` (CSV); returns the rows, in point order."""
    import ray

    from hic_tools.analysis.scenario import Scenario

    scn = Scenario.from_config(config, params)
    if w_labels == ["all"]:
        from hic_tools.analysis.stability import w_choices

        w_labels = list(w_choices(scn))
    points = grid_points(scn, axes, w_labels)
    names = list(points[0])
    done = _read(out)
    todo = [(i, p) for i, p in enumerate(points) if _key(p) not in done]
    if progress:
        print(f"[sweep] {len(points)} points, {len(points) - len(todo)} already in {out}"
              + (" (resuming)" if len(todo) < len(points) and done else ""), file=sys.stderr, flush=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = ["point", "point_key", *names, *COLUMNS]
    new_file = not out.exists() or out.stat().st_size == 0
    if todo:
        try:
            if address:
                ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR)
            else:  # "local": always a new local instance, never a cluster someone else started on this machine
                ray.init(address="local", num_cpus=workers, include_dashboard=False, log_to_driver=False,
                         logging_level=logging.ERROR)
        except Exception as exc:  # noqa: BLE001 - Ray's own errors (no cluster there, a socket path too long)
            raise HicError(f"cannot start Ray{' at ' + address if address else ''}: {type(exc).__name__}: "
                           f"{' '.join(str(exc).split())[:300]}") from None
        task = ray.remote(num_cpus=1)(evaluate)
        pending = {}
        for i, p in todo:
            extra = point_params(scn, axes, p)
            pending[task.remote(str(scn.config), list(params or []) + extra, p.get("W"), duration, tolerance)] = (i, p)
        t0 = time.monotonic()
        with out.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=header)
            if new_file:
                w.writeheader()
            finished = 0
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    i, p = pending.pop(ref)
                    row = {"point": i, "point_key": _key(p), **p, **ray.get(ref)}
                    w.writerow(row)
                    f.flush()
                    done[row["point_key"]] = {k: "" if v is None else str(v) for k, v in row.items()}  # as read back
                    finished += 1
                if progress:
                    el = time.monotonic() - t0
                    eta = el / finished * (len(todo) - finished)
                    print(f"\r[sweep] {finished}/{len(todo)} points  {el:5.0f} s  eta {eta:4.0f} s", end="",
                          file=sys.stderr, flush=True)
        el = time.monotonic() - t0
        if progress:
            print(file=sys.stderr)
        print(f"[sweep] computed {len(todo)} points in {el:.2f} s after Ray started ({len(todo) / el:.2f} points/s)",
              file=sys.stderr, flush=True)
        ray.shutdown()
    rows = [done[_key(p)] for p in points]  # this grid's, in point order
    mine = {_key(p) for p in points}
    others = [r for k, r in done.items() if k not in mine]  # rows of another grid in the same file: kept
    with out.open("w", newline="") as f:  # sorted by point: the same file whatever the workers' order
        w = csv.DictWriter(f, fieldnames=header, extrasaction="ignore")
        w.writeheader()
        for r in rows + others:
            w.writerow({k: r.get(k, "") for k in header})
    return rows


def plot_map(rows: list[dict[str, Any]], axes: list[Axis], path: pathlib.Path, metric: str = "verdict",
             mark: tuple[float, float] | None = None, title: str = "") -> pathlib.Path:
    """A PNG heat map of ``metric`` over the first two axes, one panel per W choice (if swept); the
    config's own point marked with a star."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if len(axes) < 2:
        raise ConfigError("--grid", "a map needs two grid axes")
    ax_x, ax_y = axes[0], axes[1]
    labels = list(dict.fromkeys(r.get("W", "") for r in rows))  # in the table's order
    fig, panels = plt.subplots(1, len(labels), figsize=(5.2 * len(labels), 4.6), squeeze=False)
    xs, ys = np.array(ax_x.values), np.array(ax_y.values)
    for panel, label in zip(panels[0], labels, strict=True):
        Z = np.full((ys.size, xs.size), np.nan)
        for r in rows:
            if r.get("W", "") != label:
                continue
            i = int(np.argmin(np.abs(xs - float(r[ax_x.name]))))
            j = int(np.argmin(np.abs(ys - float(r[ax_y.name]))))
            if metric == "verdict":
                Z[j, i] = 1.0 if r["stable"] in (True, "True") else 0.0
            else:
                val = r[metric]
                Z[j, i] = float(val) if val not in ("", "None", None) else np.nan
        if metric == "verdict":
            cmap = matplotlib.colors.ListedColormap(["#d62728", "#2ca02c"])
            im = panel.pcolormesh(xs, ys, Z, cmap=cmap, vmin=0, vmax=1, shading="nearest")
            share = np.nanmean(Z) * 100
            panel.set_title(f"W: {label or 'as configured'} — stable {share:.0f} %", fontsize=10)
        else:
            im = panel.pcolormesh(xs, ys, Z, shading="nearest")
            fig.colorbar(im, ax=panel, label=metric)
            panel.set_title(f"W: {label or 'as configured'}", fontsize=10)
        if mark is not None:
            panel.plot(*mark, marker="*", ms=16, mec="k", mfc="gold", label="the config's point")
            panel.legend(loc="upper right", fontsize=8)
        panel.set_xlabel(ax_x.name)
        panel.set_ylabel(ax_y.name)
    if metric == "verdict":
        fig.text(0.01, 0.01, "green: bounded and on the target response; red: runaway or off it", fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def cmd_sweep(args: argparse.Namespace) -> int:
    from hic_tools.analysis.scenario import Scenario

    config = config_file(args.config, "hic sweep")
    if config is None:
        return 2
    try:
        axes = [parse_axis(g) for g in args.grid]
        out = pathlib.Path(args.out or (pathlib.Path.cwd() / "out" / "sweep" / f"{config.stem}.csv")).resolve()
        w = None if args.w_choices is None else [x for x in args.w_choices.split(",") if x]
        rows = run_sweep(str(config), axes, out, args.param, w, args.duration, args.tolerance, args.address,
                         args.workers, progress=not args.quiet)
        png = None
        if len(axes) >= 2:
            scn = Scenario.from_config(config, args.param)
            base = [_base_value(scn, a) for a in axes[:2]]
            mark = tuple(float(b[a.index]) if a.index is not None else float(b) for a, b in zip(axes[:2], base,
                                                                                               strict=True))
            png = plot_map(rows, axes, out.with_suffix(".png"), args.metric, mark,
                           f"{config.name}: {args.metric} over {axes[0].name} x {axes[1].name}")
    except HicError as exc:
        print(f"hic sweep: {exc}", file=sys.stderr)
        return 2
    stable = sum(1 for r in rows if r["stable"] in (True, "True"))
    print(f"hic sweep: {len(rows)} points, {stable} stable ({100 * stable / max(len(rows), 1):.0f} %); table {out}"
          + (f"; map {png}" if png else ""))
    return 0


def register(sub) -> None:
    p = sub.add_parser("sweep", help="the stability analysis over a grid of parameters, on Ray; table and map")
    p.add_argument("config")
    p.add_argument("--grid", action="append", required=True, metavar="NODE.PARAM[i]=START:STOP:N",
                   help="an axis (repeat for more); also NODE.PARAM=a,b,c")
    p.add_argument("-p", "--param", action="append", metavar="NODE.PARAM:=VALUE", help="set for every point")
    p.add_argument("--w-choices", nargs="?", const="all", metavar="LABELS",
                   help="also sweep nullspace_weights over the principled choices (all, or given,identity,...)")
    p.add_argument("--duration", type=float, help="sim time of each nonlinear run [s]")
    p.add_argument("--tolerance", type=float, default=0.01)
    p.add_argument("--metric", default="verdict", choices=("verdict", "spectral_radius", "settling_time",
                                                           "max_tracking_error", "runaway_time"))
    p.add_argument("--address", help="a Ray cluster's address (default: a local Ray)")
    p.add_argument("--workers", type=int, help="local Ray's CPUs (default: all)")
    p.add_argument("--out", help="the table (CSV; the map beside it as .png); default out/sweep/<config>.csv")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)
