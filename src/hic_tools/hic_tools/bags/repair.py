"""``hic bag repair BAG``: a bag cut by a crash (``kill -9`` of the recorder, a power cut) made readable by every
reader — cut to its last complete record, sealed, its metadata.yaml recounted (:func:`hic_common.bag.repair`).
hic's own reader (``hic check``, ``hic plot``) reads such a bag as it is; rosbags and ``ros2 bag`` need the seal."""

from __future__ import annotations

import argparse
import pathlib
import sys

from hic_common.bag import repair


def cmd_repair(args: argparse.Namespace) -> int:
    bag = pathlib.Path(args.bag)
    try:
        messages, cut = repair(bag)
    except (OSError, ValueError) as exc:
        print(f"hic bag repair: {bag}: {exc}", file=sys.stderr)
        return 1
    if cut is not None:
        print(f"hic bag repair: {bag}: cut {cut} bytes after its last complete record, sealed; {messages} messages "
              "read")
    else:
        print(f"hic bag repair: {bag}: ends properly, left as it is ({messages} messages)")
    return 0


def register(sub) -> None:
    p = sub.add_parser("bag", help="bag tools: repair a bag cut by a crash")
    tools = p.add_subparsers(dest="bag_command", required=True)
    r = tools.add_parser("repair", help="cut a crashed bag to its last complete record and seal it")
    r.add_argument("bag", help="the bag folder (or its .mcap file)")
    r.set_defaults(func=cmd_repair)
