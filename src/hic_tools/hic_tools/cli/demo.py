"""``hic demo``: the main job. The paper's scenario over ROS in both modes, two bags, the figure, the table;
``--multipoint``: the paper's arm pushed at the elbow with an impedance point there (config/paper_elbow.yaml);
``--contact``: the Panda pressing on a table and sliding along it, MuJoCo engine (config/panda_table.yaml),
the figure with the hand's contact force."""

from __future__ import annotations

import argparse
import pathlib
import shutil

from hic_tools.bags.plot import load_run, plot_runs, table
from hic_tools.supervisor.run import print_summary, run_system

__all__ = ["register"]


DEMOS = {  # which: (config, the bags' stem, what it shows, its sim time [s]: None = the config's)
    "paper": ("paper_4link.yaml", "paper", "the paper's scenario", 1.5),
    "multipoint": ("paper_elbow.yaml", "elbow", "the paper's arm pushed at the elbow (an impedance point at "
                   "link2_tip)", 1.5),
    "contact": ("panda_table.yaml", "table", "the Panda pressing 2 cm into a table and sliding 20 cm along it "
                "(MuJoCo)", None),
}


def cmd_demo(args: argparse.Namespace) -> int:
    if args.multipoint and args.contact:
        print("hic demo: --multipoint or --contact, not both")
        return 2
    name, stem, what, duration = DEMOS["multipoint" if args.multipoint else "contact" if args.contact else "paper"]
    config = pathlib.Path(args.config or (pathlib.Path.cwd() / "config" / name)).resolve()
    duration = args.duration if args.duration is not None else duration
    out = pathlib.Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    bags = []
    for i, mode in enumerate(("impedance", "hic")):
        bag = out / f"{stem}_{mode}"
        if bag.exists():
            shutil.rmtree(bag)
        length = f"{duration} s" if duration is not None else "the config's time"
        print(f"[demo {i + 1}/3] running {what} under {mode} control for {length} of sim time over ROS, recording "
              f"{bag}", flush=True)
        overrides = {"hic_controller": [f"mode:={mode}"], "hic_recorder": [f"output:={bag}"],
                     "hic_sim": [f"duration:={duration}"] if duration is not None else []}
        code, summary = run_system(config, overrides, out / "logs" / mode, ("hic_recorder",), progress=True)
        if code != 0:
            print_summary(summary, code)
            return code
        bags.append(bag)
    print("[demo 3/3] plotting", flush=True)
    runs = [load_run(b) for b in bags]
    fig = out / f"{stem}_figures.png"
    plot_runs(runs, fig)
    print(table(runs))
    print(f"bags: {', '.join(str(b) for b in bags)}\nfigure: {fig}")
    print(f"see them side by side in a browser: scripts/hic view {' '.join(str(b) for b in bags)} "
          "(then open http://127.0.0.1:8080)")
    return 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="the main job: the paper's scenario in both modes, bags, figure, table")
    p.add_argument("--config", default=None, help="default config/paper_4link.yaml (--multipoint: "
                   "config/paper_elbow.yaml, --contact: config/panda_table.yaml)")
    p.add_argument("--multipoint", action="store_true", help="the elbow pushed while the hand holds: an impedance "
                   "point at the elbow under HIC against conventional impedance control")
    p.add_argument("--contact", action="store_true", help="the Panda pressing on a table and sliding along it "
                   "(MuJoCo; config/panda_table.yaml): the figure adds the hand's contact force")
    p.add_argument("--out", default=str(pathlib.Path.cwd() / "out" / "demo"))
    p.add_argument("--duration", type=float, default=None, help="sim time [s] (default: 1.5; --contact: the "
                   "config's 8 s)")
    p.set_defaults(func=cmd_demo)
