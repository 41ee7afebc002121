"""``hic param list|get|set NODE [NAME [VALUE]]``: a running node's parameters through its standard services.

A refused value prints the node's reason and exits 1 (what ``ros2 param set`` shows as a failure).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import yaml

__all__ = ["register"]

def _parse_value(text: str):
    value = yaml.safe_load(text)
    return value


def cmd_param(args: argparse.Namespace) -> int:
    import rclpy
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
    from rclpy.node import Node
    from rclpy.parameter import Parameter, parameter_value_to_python

    target = args.node.lstrip("/")
    if args.domain is not None:
        os.environ["ROS_DOMAIN_ID"] = str(args.domain)
    rclpy.init()
    node = Node("hic_param_client")
    try:
        def call(srv_type, name, request):
            """The service's answer. The request goes out again (every call here is idempotent) when no answer
            came within a growing wait (0.5 s, 1 s, 2 s, ...): a request sent before DDS has matched the
            server's answer to this client's reader is answered into the void, which wait_for_service does not
            rule out (seen under a loaded machine: 'did not answer' after 10 s, the server well)."""
            client = node.create_client(srv_type, f"/{target}/{name}")
            deadline = time.monotonic() + args.timeout
            if not client.wait_for_service(timeout_sec=args.timeout):
                raise SystemExit(f"hic param: node '/{target}' is not running (no /{target}/{name} service)")
            futures, wait = [], 0.5
            while True:
                futures.append(client.call_async(request))
                end = min(time.monotonic() + wait, deadline)
                while time.monotonic() < end:
                    done = next((f for f in futures if f.done() and f.result() is not None), None)
                    if done is not None:
                        return done.result()
                    rclpy.spin_once(node, timeout_sec=min(0.05, max(end - time.monotonic(), 0.0)))
                if time.monotonic() >= deadline:
                    raise SystemExit(f"hic param: /{target}/{name} did not answer {len(futures)} requests within "
                                     f"{args.timeout:g} s (--timeout): is the node's executor held up?")
                wait *= 2

        if args.action == "list":
            res = call(ListParameters, "list_parameters", ListParameters.Request())
            names = sorted(res.result.names)
            desc = call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=names))
            for d in desc.descriptors:
                print(f"  {d.name}: {d.description}" if d.description else f"  {d.name}")
            return 0
        if not args.name:
            raise SystemExit("hic param: get/set need a parameter name")
        if args.action == "get":
            res = call(GetParameters, "get_parameters", GetParameters.Request(names=[args.name]))
            if not res.values or res.values[0].type == ParameterType.PARAMETER_NOT_SET:
                print(f"hic param: node '/{target}' has no parameter '{args.name}'", file=sys.stderr)
                return 1
            print(parameter_value_to_python(res.values[0]))
            return 0
        if args.value is None:
            raise SystemExit("hic param: set needs a value")
        desc = call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=[args.name]))
        if not desc.descriptors:
            print(f"hic param: node '/{target}' has no parameter '{args.name}'", file=sys.stderr)
            return 1
        ptype = desc.descriptors[0].type
        value = _parse_value(args.value)
        try:
            if ptype == ParameterType.PARAMETER_DOUBLE:
                value = float(value)
            elif ptype == ParameterType.PARAMETER_DOUBLE_ARRAY:
                value = [float(x) for x in (value if isinstance(value, list) else [value])]
            elif ptype == ParameterType.PARAMETER_INTEGER:
                value = int(value)
            elif ptype == ParameterType.PARAMETER_STRING:
                value = str(value)
        except (TypeError, ValueError):
            print(f"hic param: '{args.value}' does not fit parameter '{args.name}'", file=sys.stderr)
            return 1
        try:
            msg: ParameterMsg = Parameter(args.name, Parameter.Type(ptype), value).to_parameter_msg()
        except (TypeError, ValueError):
            msg = Parameter(args.name, value=value).to_parameter_msg()
        res = call(SetParameters, "set_parameters", SetParameters.Request(parameters=[msg]))
        r = res.results[0]
        if not r.successful:
            print(f"hic param: '{args.name}' refused by /{target}: {r.reason}", file=sys.stderr)
            return 1
        print(f"Set parameter successful: {args.name} = {value}")
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def register(sub) -> None:
    p = sub.add_parser("param", help="list/get/set a running node's parameters")
    p.add_argument("action", choices=("list", "get", "set"))
    p.add_argument("node")
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?")
    p.add_argument("--timeout", type=float, default=10.0)
    p.add_argument("--domain", type=int, metavar="N", help="the ROS_DOMAIN_ID of the run (what hic run --domain "
                                                           "auto printed)")
    p.set_defaults(func=cmd_param)
