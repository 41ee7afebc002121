"""``hic stability CONFIG``: is this configuration stable, and what would be
(see :mod:`hic_tools.analysis.stability`)."""

from __future__ import annotations

import argparse
import json
import sys

from hic_common.errors import HicError
from hic_tools.supervisor.config_check import config_file

__all__ = ["register", "summary"]


def _shape(s) -> str:
    return "[" + ", ".join(f"{x:+.2f}" for x in s) + "]"


def summary(v, scn) -> str:
    """The human report of a :class:`~hic_tools.analysis.stability.Verdict`."""
    n, lo = v.nonlinear, v.local
    c0 = v.initial_law_condition
    lines = [f"hic stability: {scn.config.name} ({scn.controller_key}, {v.mode} mode, dt {scn.dt:g} s, "
             f"{scn.sim.integrator}, theta(0) = {_shape(scn.q0)} rad)", *(f"  ({note})" for note in scn.notes), ""]
    lines.append("well-posedness (along the run; at theta(0) in brackets):")
    lines.append(f"  cond(I + Gamma Mj M^-1), the exact theta-ddot loop's system: max "
                 f"{n.max_law_condition:.3g} [{c0[0]:.3g}]")
    lines.append(f"  cond(Lambda): max {n.max_lambda_condition:.3g} [{c0[1]:.3g}];  distance to a singularity, "
                 f"min sigma(J): {n.min_singular_value:.3g} [{c0[2]:.3g}]")
    lines.append("")
    verdict = "stable" if lo.locally_stable else ("MARGINAL" if lo.marginal else "UNSTABLE")
    lines.append(f"local (the sampled loop linearised at theta(0), at rest, F(0)): spectral radius "
                 f"{lo.spectral_radius:.6f} -> {verdict}")
    lines.append(f"  slowest mode: |mu| {lo.slowest.magnitude:.6f} (rate {lo.slowest.rate:+.3g} 1/s, "
                 f"{lo.slowest.frequency:.3g} rad/s), joint shape {_shape(lo.slowest.shape)}")
    for m in lo.unstable:
        lines.append(f"  unstable mode: |mu| {m.magnitude:.6f} (grows at {m.rate:.3g} 1/s), joint shape "
                     f"{_shape(m.shape)}")
    if lo.marginal:
        lines.append("  (a mode that neither grows nor decays: a null space no term holds, e.g. impedance mode's)")
    lines.append("")
    if n.stable:
        settle = "not within the run" if n.settling_time is None else f"{n.settling_time:.3f} s"
        lines.append(f"nonlinear (the scenario offline): STABLE: max |dX - target response| "
                     f"{n.max_tracking_error * 1e3:.3f} mm, settled at {settle}")
    else:
        lines.append(f"nonlinear (the scenario offline): UNSTABLE at {n.runaway_time:.3f} s: {n.runaway_reason}")
    for frame, d in scn.frame_disturbances:
        lines.append(f"  a push at {frame} ({d.profile}, [{', '.join(f'{x:g}' for x in d.force)}] N): in the run and "
                     "the linearisation; the hand's target is its response to the hand's own force")
    for name, e in n.point_errors.items():
        rank = n.point_ranks.get(name)
        lines.append(f"  impedance point {name}: max |dx_p - its target's response| {e * 1e3:.3f} mm"
                     + (f" (the null space left it {rank} direction{'s' if rank != 1 else ''} at worst)"
                        if rank is not None
                        else " (watched only)"))
    if n.guard_acted_at is not None:
        lines.append(f"  the stability guard acted from {n.guard_acted_at:.3f} s (fade stage up to "
                     f"{n.guard_stage_max:.2f} of 3): without it see -p hic_controller.stability_guard:=false")
    if n.tank_acted_at is not None:
        lines.append(f"  the passivity tank scaled the command from {n.tank_acted_at:.3f} s (down to "
                     f"{n.tank_min_scale:.3f}): the law put in more energy than it took back (docs/passivity.md)")
    elif scn.controller_values.get("passivity") == "tank":
        lines.append("  the passivity tank never scaled the command: the law gave back what it took here")
    if lo.locally_stable != n.stable:
        why = ("the local one is about the start at rest, the nonlinear one about the whole scenario: the force "
               "carries the arm where the law's own loop grows" if not n.stable else
               "unstable at the start, the arm moves to where it is stable")
        lines.append(f"  (the two verdicts differ: {why})")
    if v.scales:
        lines.append("")
        lines.append("largest stable scale of each gain (nonlinear run, guard off; W: the power s of W^s, 0 = none):")
        for k, c in v.scales.items():
            lines.append(f"  {k:18s} x {c:.3g}" + ("  (the search's bound)" if c in (64.0, 2.0) else "")
                         + ("  (none stable)" if c == 0.0 and k != "nullspace_weights" else ""))
    if v.w:
        lines.append("nullspace_weights choices (nonlinear run, guard off): " + ", ".join(
            f"{k}: {'stable' if ok else 'UNSTABLE'}" for k, ok in v.w.items()))
    return "\n".join(lines)


def cmd_stability(args: argparse.Namespace) -> int:
    from hic_tools.analysis.scenario import Scenario
    from hic_tools.analysis.stability import analyse

    config = config_file(args.config, "hic stability")
    if config is None:
        return 2
    try:
        scn = Scenario.from_config(config, args.param, args.arm)
        say = None if args.json else (lambda m: print(f"[stability] {m}", file=sys.stderr, flush=True))
        v = analyse(scn, args.duration, args.tolerance, scales=not args.quick, progress=say)
    except HicError as exc:
        print(f"hic stability: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(v.to_json()))
    else:
        print(summary(v, scn))
    return 0


def register(sub) -> None:
    p = sub.add_parser("stability", help="is this config stable: local, nonlinear, the gains and W that would be")
    p.add_argument("config")
    p.add_argument("-p", "--param", action="append", metavar="NODE.PARAM:=VALUE")
    p.add_argument("--duration", type=float, help="sim time of the nonlinear run [s] (default hic_sim.duration, or 2)")
    p.add_argument("--tolerance", type=float, default=0.01,
                   help="the end-effector may leave the target impedance's response by this much [m, rad]")
    p.add_argument("--arm", help="the controller (NS) of a config with several")
    p.add_argument("--quick", action="store_true", help="no gain-scale bisections and W choices")
    p.add_argument("--json", action="store_true", help="one JSON object as the last line of stdout")
    p.set_defaults(func=cmd_stability)
