"""``hic run``: start the nodes of a config as separate processes (what ``ros2 run`` starts), watch, summarise.

The supervisor ends every process when the simulator reaches its duration, when a node dies
(naming it, exit 1), on Ctrl-C, ``kill`` (SIGTERM) or a closed terminal (SIGHUP). Its summary
comes from the newest ``HicStatus``, which carries the controller's running statistics.
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import yaml

from hic_common.domain import free_domain, local_participants
from hic_common.errors import ConfigError, HicError
from hic_common.msgutil import seconds
from hic_common.node import SUPERVISOR_ENV
from hic_tools.supervisor.config_check import check_config, check_overrides, config_file, load_config, normalised
from hic_tools.topics import RECORDER_LOST_EXIT, point_input_topics, prefix, split_key, status_topic

__all__ = ["NODES", "RunSummary", "parse_overrides", "configured_nodes", "start_nodes", "stop_all", "run_system",
           "print_summary", "register"]

MONITOR_PERIOD = 0.05  # [s] how often the supervisor looks at its processes and the newest status
PROGRESS_TTY = 0.5  # [s] progress line period on a terminal
PROGRESS_LOG = 5.0  # [s] ... and into a log (stdout not a terminal)
DRAIN = 0.3  # [s] after the simulator ended: what is still in flight reaches the monitor (a recorder needs no more:
#              every node waits at exit until its readers acknowledged its last samples, and the recorder drains)
DRAIN_UNMATCHED = 10.0  # [s] ... when discovery has not matched the controller's status yet
RECORDER_START_DELAY = 0.2  # [s] the sim waits this long once a recorder listens: a writer of another process may
#                             match the recorder's reader a moment after the reader matched it (the recorder's
#                             from_first_topics says so if a first sample was lost all the same)
STOP_TIMEOUT = 5.0  # [s] SIGINT to SIGKILL
ISOLATION_PROBE = 0.5  # [s] discovery time given to find another hic system on the domain on other hosts
ISOLATION_PROBE_LOCAL = 6.0  # [s] ... and at most this long for this machine's participants on the domain to be
#                       named (a busy run on a loaded 2-core machine answered discovery after more than 2 s)

NODES = {  # node name -> (package, executable)
    "hic_sim": ("hic_sim", "hic_sim"),
    "hic_robot": ("hic_robot", "hic_robot"),  # the one-process loop: the plant and the controller in one
    "hic_controller": ("hic_controller", "hic_controller"),
    "hic_disturbance": ("hic_sim", "hic_disturbance"),
    "hic_recorder": ("hic_tools", "hic_recorder"),
}


def install_prefix() -> pathlib.Path:
    env = os.environ.get("HIC_INSTALL")
    if env:
        return pathlib.Path(env)
    from ament_index_python.packages import get_package_prefix

    return pathlib.Path(get_package_prefix("hic_sim"))


def executable(key: str) -> pathlib.Path:
    pkg, exe = NODES[split_key(key)[1]]
    return install_prefix() / "lib" / pkg / exe


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen
    log: pathlib.Path
    ended: bool = False


@dataclass
class RunSummary:
    """What a run ended with: the newest HicStatus' running statistics, per controller.

    The fields are the first controller's (the only one in a single-arm run); ``controllers``
    holds every controller's, by its config section (``hic_controller``, ``left_arm/hic_controller``).
    """

    sim_time: float = 0.0
    cycles: int = 0
    max_leak: float = 0.0
    max_error: float = 0.0
    final_error: list = field(default_factory=list)
    faults: set = field(default_factory=set)
    max_motion: list | None = None
    stop: str = ""  # the safe stop acting at the end ('' none; zero, braking, holding)
    stop_time: float = math.nan  # [s] when it stopped
    stop_cause: str = ""  # the fault message of the first stopped status
    stop_max_speed: float = 0.0  # [rad/s] the largest |θ̇| after the stop
    controllers: dict = field(default_factory=dict)
    data_lost: str = ""  # the recorder's DATA LOST line, if it lost samples
    robot_periods: int = 0  # a robot's own 1 ms periods (hic_robot on a Franka; 0: no such robot)
    robot_missed: int = 0  # of them, without a command in time
    tank: tuple | None = None  # passivity tank at the end: (T, T_a [J], α_s, α_a, scaling); None: none

    def take(self, m) -> None:
        """Fold in a newer status of this controller."""
        self.sim_time = max(self.sim_time, seconds(m.header.stamp))
        self.cycles = m.cycles
        self.robot_periods, self.robot_missed = m.robot_periods, m.robot_periods_missed
        self.max_leak = m.max_nullspace_leak
        self.max_error = m.max_ee_error
        if m.ee_error:
            self.final_error = list(m.ee_error)
        if m.max_joint_motion:
            self.max_motion = list(m.max_joint_motion)
        self.faults = set(m.faults_seen)
        if math.isfinite(m.tank_energy):
            self.tank = (m.tank_energy, m.tank_subtask_energy, m.tank_scale, m.tank_subtask_scale, m.tank_acting)
        if m.runaway_stopped:
            if not self.stop:
                self.stop_cause = m.fault_message
            self.stop, self.stop_time, self.stop_max_speed = m.safe_stop or "zero", m.safe_stop_since, \
                m.safe_stop_max_speed


def parse_overrides(items: list[str]) -> dict[str, list[str]]:
    """``NODE.PARAM:=VALUE`` items (NODE may be NS/NODE) -> {node key: ["PARAM:=VALUE", ...]}."""
    out: dict[str, list[str]] = {}
    for item in items:
        if ":=" not in item or "." not in item.split(":=", 1)[0]:
            raise SystemExit(f"hic run: -p takes NODE.PARAM:=VALUE, got '{item}'")
        lhs, value = item.split(":=", 1)
        node, param = lhs.split(".", 1)
        if split_key(node)[1] not in NODES:
            raise SystemExit(f"hic run: unknown node '{node}' in '{item}' (nodes: {', '.join(NODES)}, "
                             "each optionally NS/NODE)")
        out.setdefault(node.strip("/"), []).append(f"{param}:={value}")
    return out


def configured_nodes(cfg: dict, overrides: dict[str, list[str]], extra_nodes: tuple[str, ...] = ()) -> list[str]:
    """The node keys a run starts: the config's sections (``NAME`` or ``NS/NAME``), those the overrides
    name, and the extra ones; the simulator first, then controllers, disturbances, recorder."""
    keys = [k.strip("/") for k in cfg if isinstance(k, str) and split_key(k)[1] in NODES]
    keys += [k for k in (*overrides, *extra_nodes) if k not in keys and split_key(k)[1] in NODES]
    order = {name: i for i, name in enumerate(NODES)}
    return sorted(dict.fromkeys(keys), key=lambda k: order[split_key(k)[1]])


ENDS_THE_RUN = ("hic_sim", "hic_robot")  # the node whose end (its duration) ends the run
CONTROLLER_NODES = ("hic_controller", "hic_robot")  # the nodes that run the law and publish its status


def check_one_loop_alone(keys: list[str]) -> None:
    """ConfigError when a one-process hic_robot shares its namespace with a hic_sim or a hic_controller: it runs
    the controller and its plant itself, and the other would publish the same joint states or commands (the
    run then waited for ever on commands the simulator refused)."""
    for key in keys:
        ns, name = split_key(key)
        if name != "hic_robot":
            continue
        beside = [k for k in keys if k != key and split_key(k)[0] == ns and split_key(k)[1] in ("hic_sim",
                                                                                           "hic_controller")]
        if beside:
            where = f"namespace '/{ns}'" if ns else "the root namespace"
            raise ConfigError("", f"'{key}' runs its controller and its robot in one process; {beside} in {where} "
                                  "would publish the same joint states and commands: run one or the other (a -p "
                                  f"{key}.PARAM override starts a {key} too)")


def controllers(keys: list[str]) -> list[str]:
    """The nodes that run a controller and publish its status: the controller nodes, the one-process loop."""
    return [k for k in keys if split_key(k)[1] in CONTROLLER_NODES]


def start_nodes(keys: list[str], config: pathlib.Path, overrides: dict[str, list[str]],
                logdir: pathlib.Path) -> list[Proc]:
    """Each node of ``keys`` as its own process, given ``config`` and its overrides, as ros2 run starts it."""
    logdir.mkdir(parents=True, exist_ok=True)
    procs = []
    env = {**os.environ, SUPERVISOR_ENV: str(os.getpid())}  # each node ends when this process is gone
    for key in keys:
        ns, _name = split_key(key)
        args = [str(executable(key)), "--ros-args", "--params-file", str(config)]
        if ns:
            args += ["-r", f"__ns:=/{ns}"]
        for ov in overrides.get(key, []):
            args += ["-p", ov]
        log = logdir / f"{key.replace('/', '.')}.log"
        popen = subprocess.Popen(args, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True,
                                 env=env)
        procs.append(Proc(key, popen, log))
    return procs


def stop_all(procs: list[Proc], timeout: float = STOP_TIMEOUT) -> None:
    """SIGINT every live process, wait, then SIGKILL what is left: nothing stays behind."""
    for p in procs:
        if p.popen.poll() is None:
            try:
                p.popen.send_signal(signal.SIGINT)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.popen.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.popen.kill()
            p.popen.wait()


def _tail(path: pathlib.Path, n: int = 8) -> str:
    try:
        return "\n".join("    " + line for line in path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def cmd_run(args: argparse.Namespace) -> int:
    config = config_file(args.config, "hic run")
    if config is None:
        return 2
    overrides = parse_overrides(args.param or [])
    try:
        robot_node = "hic_robot" in load_config(config)  # the config's controller is hic_robot's loop
    except HicError as exc:
        print(f"hic run: {exc}", file=sys.stderr)
        return 2
    robot_loop = args.one_process or robot_node
    if args.duration is not None:  # the node whose end ends the run
        overrides.setdefault("hic_robot" if robot_node else "hic_sim", []).append(f"duration:={args.duration}")
    extra: tuple[str, ...] = ()
    if args.bag and not args.one_process:
        bag = pathlib.Path(args.bag).resolve()
        if robot_loop:  # the loop records every cycle itself, from inside its process
            overrides.setdefault("hic_robot", []).append(f"bag:={bag}")
        else:
            overrides.setdefault("hic_recorder", []).append(f"output:={bag}")
            extra = ("hic_recorder",)
    logdir = pathlib.Path(args.logdir) if args.logdir else fresh_logdir(pathlib.Path.cwd() / "log" / "run")
    try:
        if args.one_process:
            config, overrides = one_process(config, overrides, args.bag, logdir)
        if args.domain is not None:
            d = free_domain() if args.domain == "auto" else int(args.domain)
            os.environ["ROS_DOMAIN_ID"] = str(d)  # this process's DDS and every node it starts
            print(f"hic run: ROS_DOMAIN_ID={d} (from another terminal: scripts/hic param --domain {d} ..., "
                  f"or export ROS_DOMAIN_ID={d})", flush=True)
        view = start_view(args, logdir, "hic_robot" if robot_loop else "hic_controller") if args.view else None
        try:
            code, summary = run_system(config, overrides, logdir, extra, progress=not args.quiet)
        finally:
            if view is not None:
                stop_all([view])
    except HicError as exc:
        print(f"hic run: {exc}", file=sys.stderr)
        return 2
    print_summary(summary, code)
    return code


def fresh_logdir(root: pathlib.Path) -> pathlib.Path:
    """A new folder under ``root`` named by the time (``20261225-013000``; ``-2``, ``-3``, ... for a second run
    started within the same second: two runs never write into each other's logs)."""
    root.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for n in range(1, 1000):
        path = root / (stamp if n == 1 else f"{stamp}-{n}")
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue
    raise HicError(f"hic run: 999 log folders for {stamp} under {root} already: pass --logdir")


def start_view(args: argparse.Namespace, logdir: pathlib.Path, controller: str) -> Proc:
    """``hic view`` beside the run (its own process: it waits for the controller, joins as a best-effort
    reader, and ends with the run)."""
    logdir.mkdir(parents=True, exist_ok=True)
    log = logdir / "hic_view.log"
    cmd = [sys.executable, "-m", "hic_tools.cli", "view", "--port", str(args.view_port), "--host", args.view_host,
           "--timeout", "120", "--controller", controller]
    popen = subprocess.Popen(cmd, stdout=log.open("w"), stderr=subprocess.STDOUT, start_new_session=True)
    print(f"hic run: the live view at http://{args.view_host}:{args.view_port} (once the controller is up; "
          f"log {log})", flush=True)
    return Proc("hic_view", popen, log)


class DomainBusy(HicError):
    """Another hic system (or its topics) is on this run's ROS domain."""


def domain_id() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)


def other_system(node, wait: float = None, local: int = 0) -> str:
    """What of another hic system ``node`` discovers on its domain ('' when nothing): a simulator or
    controller node (any namespace), or publishers on the topics a simulator owns. It looks for ``wait`` [s]
    (ISOLATION_PROBE), and longer (up to ISOLATION_PROBE_LOCAL) until it has named at least ``local`` other
    nodes: this machine's other participants on the domain, each holding a node or more."""
    wait = ISOLATION_PROBE if wait is None else wait
    start = time.monotonic()
    me = node.get_fully_qualified_name()

    def named() -> int:
        return sum(1 for name, ns in node.get_node_names_and_namespaces() if f"{ns.rstrip('/')}/{name}" != me)

    def searching() -> bool:
        elapsed = time.monotonic() - start
        return elapsed < wait or (elapsed < max(wait, ISOLATION_PROBE_LOCAL) and named() < local)

    def look() -> list[str]:
        found = [f"node {ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()
                 if name in ("hic_sim", "hic_controller", "hic_robot", "hic_run_monitor")
                 and f"{ns.rstrip('/')}/{name}" != me]
        for topic in ("/clock", "/joint_states"):
            pubs = node.get_publishers_info_by_topic(topic)
            names = sorted({f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in pubs
                            if "_UNKNOWN_" not in p.node_name})
            if pubs:
                found.append(f"{len(pubs)} publisher(s) on {topic}" + (f" ({', '.join(names)})" if names else ""))
        return found

    found: list[str] = []
    while searching() and not found:
        time.sleep(0.1)
        found = look()
    if found:  # a moment more for discovery to name what it found
        time.sleep(0.3)
        found = look() or found
    return "; ".join(dict.fromkeys(found))


def start_order(cfg: dict, keys: list[str], overrides: dict[str, list[str]]) -> dict[str, list[str]]:
    """The overrides that order the start (a copy of ``overrides`` with them first): the simulator's step 0
    waits for every controller, recorder and disturbance (and this monitor) to match; the recorder records every
    arm's topics and snapshots every controller unless the config chooses."""
    ctrls = controllers(keys)
    disturbances = [k for k in keys if split_key(k)[1] == "hic_disturbance"]
    listeners = len(ctrls) + sum(1 for n in keys if split_key(n)[1] == "hic_recorder")
    out = {k: list(v) for k, v in overrides.items()}
    sim = out.setdefault("hic_sim", [])
    sim.insert(0, f"start_subscribers:={listeners}")
    sim.insert(0, "start_nodes:=['hic_run_monitor']")  # its discovery: before step 0
    if disturbances:
        # lockstep applies F(t_k) from the first step: start only once every disturbance is matched
        sim.insert(0, "wait_for_wrench:=always")
        sim.insert(0, f"start_wrench_publishers:={len(disturbances)}")
    if "hic_recorder" in keys:
        own = (cfg.get("hic_recorder") or {}).get("ros__parameters") or {}
        rec = out.setdefault("hic_recorder", [])
        sim_cfg = (cfg.get("hic_sim") or {}).get("ros__parameters") or {}
        mujoco = sim_cfg.get("engine") == "mujoco" or "engine:=mujoco" in sim
        if "topics" not in own:  # (the MuJoCo engine's contact points too: hic view draws them)
            rec.insert(0, recorder_topics(ctrls, disturbances, sensor_topics(cfg) + (["/contacts"] if mujoco else [])))
        if "from_first_topics" not in own:  # published from step 0 only, once the recorder is there
            rec.insert(0, "from_first_topics:=" + repr(first_sample_topics(ctrls)))
        if "snapshot_nodes" not in own:
            # the MuJoCo engine's scene goes into the bag with the simulator's parameters (hic view draws it)
            rec.insert(0, "snapshot_nodes:=" + repr(list(ctrls) + (["hic_sim"] if mujoco else [])))
        # The recorder's readers see every publisher before it subscribes /joint_states, but a
        # writer may match a reader a little later than the reader matches it: give that time.
        sim.insert(0, f"start_delay:={RECORDER_START_DELAY}")
    return out


def robot_start_order(keys: list[str], overrides: dict[str, list[str]]) -> dict[str, list[str]]:
    """A run of hic_robot loops: each loop's simulated robot (robot_ip sim) waits for its namespace's disturbance
    publishers before the loop starts, so no push is lost to discovery (a copy of ``overrides``)."""
    out = {k: list(v) for k, v in overrides.items()}
    for key in keys:
        if split_key(key)[1] != "hic_robot":
            continue
        ns = split_key(key)[0]
        n = sum(1 for k in keys if split_key(k) == (ns, "hic_disturbance"))
        if n:
            out.setdefault(key, []).insert(0, f"sim_wrench_publishers:={n}")
    return out


def join_domain(check_domain: bool):
    """This process's monitor node on the domain (rclpy initialised without its signal handlers); DomainBusy when
    another hic system already runs there (the check first asks whether a local process holds the domain's DDS
    ports: then discovery gets the time a loaded machine needs to name them)."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    local = local_participants(domain_id())  # (before this process's own)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("hic_run_monitor")
    try:
        if check_domain and (other := other_system(node, ISOLATION_PROBE, local)):
            raise DomainBusy(f"another hic system is running on ROS_DOMAIN_ID={domain_id()} ({other}): its "
                             "messages would mix with this run's. Stop it, or run this one on a domain of its "
                             "own: --domain auto (or --domain N, or export ROS_DOMAIN_ID=N)")
    except BaseException:
        leave_domain(node)
        raise
    return node


def leave_domain(node) -> None:
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()


def watch(procs: list[Proc], summary: RunSummary, executor, timeout: float | None, progress: bool) -> int:
    """Watch the nodes until the simulator (or every arm's loop) ends (0, or 1 when one failed), another node
    dies (1, named with its log) or ``timeout`` [s] passes (1); the newest statuses taken meanwhile, progress
    printed. KeyboardInterrupt passes through (a signal)."""
    ends = [p for p in procs if split_key(p.name)[1] in ENDS_THE_RUN]  # the simulator, or every arm's loop
    started, last_print, tty = time.monotonic(), 0.0, sys.stdout.isatty()
    while True:
        time.sleep(MONITOR_PERIOD)
        executor.spin_once(timeout_sec=0.0)
        dead = [p for p in procs if p not in ends and p.popen.poll() is not None]
        failed = [p for p in ends if p.popen.poll() not in (None, 0)]
        sim = failed[0] if failed else ends[0]  # the one to report: a loop that failed, else the first
        if dead:
            p = dead[0]
            print(f"\nhic run: node '{p.name}' died (exit code {p.popen.returncode}); stopping the others. "
                  f"Its log ({p.log}):\n{_tail(p.log)}", file=sys.stderr)
            return 1
        if failed or all(p.popen.poll() is not None for p in ends):
            rc = sim.popen.returncode
            if rc != 0:
                print(f"\nhic run: node '{sim.name}' ended with exit code {rc}. Its log ({sim.log}):\n"
                      f"{_tail(sim.log)}", file=sys.stderr)
                return 2 if rc == 2 else 1  # 2: it refused to start (a parameter, no robot): the log says why
            return 0
        if timeout is not None and time.monotonic() - started > timeout:
            print(f"\nhic run: timed out after {timeout} s", file=sys.stderr)
            return 1
        if progress and time.monotonic() - last_print > (PROGRESS_TTY if tty else PROGRESS_LOG):
            last_print = time.monotonic()
            line = f"  sim time {summary.sim_time:7.3f} s   cycles " + " ".join(
                f"{c.cycles:6d}" for c in summary.controllers.values())
            print("\r" + line if tty else line, end="" if tty else "\n", flush=True)


def drain(executor, status_subs: list, summary: RunSummary, ctrls: list[str], procs: Sequence[Proc],
          completed: bool) -> None:
    """Take what is still in flight from the simulator's last step (longer while discovery has not matched the
    status of a controller that ran: the run ``completed``, its controller still running)."""
    end = time.monotonic() + DRAIN
    running = {p.name for p in procs if p.popen.poll() is None}
    unseen = [k for k in ctrls if summary.controllers[k].cycles == 0]
    # a status never seen whose publisher is not matched, from a controller still running after a run that went
    # to its end: discovery may still deliver it. A status seen and now unmatched, a controller that has exited (a
    # one-process hic_robot ends the run so, or refused to start), or a run whose simulator failed (at its start:
    # the controller had nothing to run on) sends nothing that waiting would bring.
    if completed and any(k in running for k in unseen) and any(s.get_publisher_count() == 0 for s in status_subs):
        end = time.monotonic() + DRAIN_UNMATCHED
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        if unseen and all(summary.controllers[k].cycles > 0 for k in unseen):
            break  # the late match delivered the newest status


TAIL_SLACK = 0.01  # a bag may hold this fraction fewer states than the controller cycled on (exact re-sends dropped)


def recorder_output(overrides: dict[str, list[str]], key: str) -> pathlib.Path | None:
    """The bag folder a recorder was given (its ``output:=`` override), None when it was not."""
    out = [o.split(":=", 1)[1] for o in overrides.get(key, []) if o.startswith("output:=")]
    return pathlib.Path(out[-1]) if out else None


def unrecorded_tail(bag: pathlib.Path | None, summary: RunSummary) -> str:
    """What the bag lacks that the run is known to have produced ('' nothing): every controller cycle took
    one ``/joint_states`` sample, so the bag must hold about as many (TAIL_SLACK) as the controller that cycled
    most. The recorder's own count, from the publishers' sequence numbers, sees only the gaps between samples it
    received: a recorder that stopped receiving (a stall, a transport that dropped it) leaves no gap, only a
    missing tail."""
    from hic_common.bag import message_counts

    held = message_counts(bag).get("/joint_states") if bag is not None else None
    cycles = max((c.cycles for c in summary.controllers.values()), default=0)
    if held is None or held >= (1.0 - TAIL_SLACK) * cycles - 2:
        return ""
    return (f"/joint_states holds {held} samples, the controller cycled on {cycles}: the recorder stopped "
            f"receiving (at least {cycles - held} missing, no gap in what it got; its log says when it last wrote)")


def run_system(config: pathlib.Path, overrides: dict[str, list[str]], logdir: pathlib.Path,
               extra_nodes: tuple[str, ...] = (), progress: bool = True,
               timeout: float | None = None, check_domain: bool = True) -> tuple[int, RunSummary]:
    """Start the nodes, watch them until the simulator ends; end every process. Returns (code, summary)."""
    from hic_common.executor import LeanExecutor
    from hic_common.qos import STATUS_LATEST
    from hic_msgs.msg import HicStatus

    summary = RunSummary()
    config, cfg = checked_config(config, overrides, logdir)  # ConfigError before anything starts
    keys = configured_nodes(cfg, overrides, extra_nodes)
    if not any(split_key(k)[1] in ENDS_THE_RUN for k in keys):
        raise ConfigError("", f"{config} configures no hic_sim node (nor a one-process hic_robot)")
    check_one_loop_alone(keys)
    ctrls = controllers(keys)
    if "hic_sim" in keys:
        overrides = start_order(cfg, keys, overrides)
    else:
        overrides = robot_start_order(keys, overrides)

    # Ctrl-C, kill (SIGTERM) and a closed terminal (SIGHUP) all end every node: the nodes run in
    # sessions of their own, so nothing but this process would stop them. (Set before the nodes
    # start, and also when this process was started with SIGINT ignored, e.g. in the background.)
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    node = join_domain(check_domain)
    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        procs = start_nodes(keys, config, overrides, logdir)
    except BaseException:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        leave_domain(node)
        raise

    # the status carries each controller's running statistics: the newest one is the summary
    for key in ctrls:
        summary.controllers[key] = summary if key == ctrls[0] else RunSummary()
    # Only the newest status matters (depth 1), taken a few times a second: the monitor costs the
    # 1 kHz loop nothing but the samples DDS hands over, and no Python callback per cycle. The
    # status is transient local, so the newest one arrives however late discovery matches us.
    status_subs = [node.create_subscription(HicStatus, status_topic(key), summary.controllers[key].take,
                                            STATUS_LATEST) for key in ctrls]
    executor = LeanExecutor(node)  # takes every ready message at each call
    started = time.monotonic()
    interrupted = False
    try:
        code = watch(procs, summary, executor, timeout, progress)
    except KeyboardInterrupt:
        interrupted = True
        code = 130
        for sig in previous:  # a second signal must not cut the clean-up below short
            signal.signal(sig, signal.SIG_IGN)
    finally:
        if not interrupted:
            drain(executor, status_subs, summary, ctrls, procs, completed=code == 0)
        leave_domain(node)
        stop_all(procs)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if progress:
            print()
    summary.wall = time.monotonic() - started  # type: ignore[attr-defined]
    for p in procs:  # the recording: a topic that lost samples fails the run, named
        if split_key(p.name)[1] != "hic_recorder":
            continue
        lost = ""
        if p.popen.returncode == RECORDER_LOST_EXIT:
            lines = [ln for ln in p.log.read_text(errors="replace").splitlines() if "DATA LOST" in ln]
            lost = lines[-1].split("DATA LOST: ", 1)[-1] if lines else "see its log"
        elif code == 0 and p.popen.returncode == 0:  # a run and a recording that ended as complete: its tail
            lost = unrecorded_tail(recorder_output(overrides, p.name), summary)
        if lost:
            summary.data_lost = lost
            print(f"hic run: the recording lost data ({p.log}): {lost}", file=sys.stderr)
            code = code or 1
    for key, c in summary.controllers.items():
        if code == 0 and "runaway stopped" in c.faults:
            print(f"hic run: controller '{key}' detected a runaway and stopped safely (see its log)", file=sys.stderr)
            code = 1
    return code, summary


def one_process(config: pathlib.Path, overrides: dict[str, list[str]], bag: str | None,
                logdir: pathlib.Path) -> tuple[pathlib.Path, dict[str, list[str]]]:
    """The config as ``hic_robot`` nodes (the controller inside its robot's loop, hic_robot.parameters'
    ``from_sections``): the controller's section and its ``-p`` as they are, the simulator's plant and duration,
    the disturbance's profile in-process; lockstep becomes pacing ``fast`` (every cycle, as fast as it goes:
    the same run), realtime stays realtime; ``bag`` records from inside the process. Several arms (controllers in
    namespaces, the simulator's ``effort_groups``): one loop per arm, ``NS/hic_robot``, each stepping its own
    joints of the plant with the other joints held where the simulator starts them (exact for arms whose
    dynamics do not couple, as on a fixed torso: Baxter's), each with its own disturbance, its bag in
    ``bag/NS``; only the first publishes /clock. Returns the derived config (in ``logdir``) and no further
    overrides. ConfigError for what the loops do not run (a second disturbance for one arm, an arm of no
    group)."""
    from hic_robot.parameters import from_sections

    _file, cfg = checked_config(config, overrides, logdir)  # checked as the DDS nodes would check it
    keys = configured_nodes(cfg, overrides)
    ctrls = [k for k in keys if split_key(k)[1] == "hic_controller"]
    disturbances = [k for k in keys if split_key(k)[1] == "hic_disturbance"]
    others = [k for k in keys if split_key(k)[1] not in ("hic_sim", "hic_controller", "hic_disturbance",
                                                         "hic_recorder", "hic_robot")]
    by_ns = {}
    for d in disturbances:
        by_ns.setdefault(split_key(d)[0], []).append(d)
    doubled = [ds for ds in by_ns.values() if len(ds) > 1]
    if others or doubled or (len(ctrls) <= 1 and len(disturbances) > 1):
        raise ConfigError("--one-process", f"{config}: {', '.join(others or doubled[0] if doubled else disturbances)}"
                                           " cannot run in the one-process loop (one disturbance per arm, at its "
                                           "hand or at its apply_frame)")

    def section(key: str) -> dict:
        values = dict(((cfg.get(key) or {}).get("ros__parameters")) or {})
        for item in overrides.get(key, []):
            name, value = item.split(":=", 1)
            values[name] = yaml.safe_load(value) if value.strip() else ""
        return values

    sim = section("hic_sim")
    pacing = "realtime" if sim.get("clock_mode") == "realtime" else "fast"
    out = {}
    if len(ctrls) <= 1:
        params = from_sections(section(ctrls[0]) if ctrls else {}, sim, section(disturbances[0]) if disturbances
                               else None)
        params["pacing"] = pacing
        params.update(section("hic_robot"))  # the loop's own parameters, given as -p hic_robot.NAME:=VALUE
        if bag:
            params["bag"] = str(pathlib.Path(bag).resolve())
        out["hic_robot"] = {"ros__parameters": normalised_values(params)}
    else:
        for i, key in enumerate(ctrls):
            ns = split_key(key)[0]
            ctrl = section(key)
            arm_sim = arm_plant(sim, ctrl, ns, config)
            dist = section(by_ns[ns][0]) if ns in by_ns else None
            params = from_sections(ctrl, arm_sim, dist)
            params["pacing"] = pacing
            params["publish_clock"] = i == 0  # one clock for the run
            params["locked_positions"] = {**arm_sim["_locked"], **(ctrl.get("locked_positions") or {})}
            pushed_at = arm_sim["_ee_frame"]  # where the simulator pushed this arm, if not at its controller's hand
            if dist is not None and pushed_at and pushed_at != ctrl.get("ee_frame") and not dist.get("apply_frame"):
                params["disturbance_apply_frame"] = pushed_at
            params.update(section(f"{ns}/hic_robot"))
            if bag:
                params["bag"] = str(pathlib.Path(bag).resolve() / ns)
            out[f"{ns}/hic_robot"] = {"ros__parameters": normalised_values(params)}
    logdir.mkdir(parents=True, exist_ok=True)
    derived = logdir / "one_process.yaml"
    derived.write_text(f"# {config} as one process per arm (hic run --one-process)\n"
                       + yaml.safe_dump(out, sort_keys=False))
    return derived, {}


def arm_plant(sim: dict, ctrl: dict, ns: str, config: pathlib.Path) -> dict:
    """The simulator's plant for one arm's loop: its joints' start positions, the other joints locked where the
    simulator starts them (``locked_positions``), dt, integrator, duration; ``_ee_frame`` where the simulator
    applies this arm's disturbance (its group's end-effector)."""
    joints, q0 = list(sim.get("joints") or []), list(sim.get("initial_positions") or [])
    mine = list(ctrl.get("joints") or [])
    groups = sim.get("group_joints") or {}
    if not mine or ns not in groups or set(mine) != set(groups[ns]) or len(q0) != len(joints):
        raise ConfigError("--one-process", f"{config}: arm '{ns}' needs its joints in the controller's joints, the "
                                           "simulator's group_joints and joints, and initial_positions for each")
    start = dict(zip(joints, q0, strict=True))
    out = {k: sim[k] for k in ("dt", "integrator", "substeps", "duration", "realtime_priority") if k in sim}
    out["initial_positions"] = [float(start[j]) for j in mine]
    out["_locked"] = {j: float(v) for j, v in start.items() if j not in mine}
    out["_ee_frame"] = (sim.get("group_ee_frames") or {}).get(ns, "")
    return out


def normalised_values(values: dict) -> dict:
    """``values`` as the node reads them (integers meant as doubles made doubles): config_check's rule."""
    return normalised({"hic_robot": {"ros__parameters": values}})["hic_robot"]["ros__parameters"]


def checked_config(config: pathlib.Path, overrides: dict[str, list[str]],
                   logdir: pathlib.Path) -> tuple[pathlib.Path, dict]:
    """The config checked against the nodes' schemas (ConfigError naming the first problem), and the
    file the nodes are given: the config itself, or a copy normalised into ``logdir`` where it has
    integers meant as doubles. Returns (that file, the parsed config)."""
    cfg = load_config(config)
    check_config(cfg, config)
    check_overrides(overrides)
    fixed = normalised(cfg)
    if yaml.safe_dump(fixed) == yaml.safe_dump(cfg):  # (1 == 1.0 for ==: compare as YAML)
        return config, cfg  # as it is: exactly what ros2 run ... --params-file CONFIG is given
    logdir.mkdir(parents=True, exist_ok=True)
    effective = logdir / "config.yaml"
    effective.write_text(f"# {config}, checked and normalised by hic run (integers meant as doubles)\n"
                         + yaml.safe_dump(fixed, sort_keys=False))
    return effective, fixed


def sensor_topics(cfg: dict) -> list[str]:
    """The link sensors a run's impedance points read, recorded so that ``hic check`` replays them: each
    controller's point inputs in its namespace, and the simulator's own (``ft_frames``,
    ``publish_external_torques``) of a one-arm run."""
    sim = (cfg.get("hic_sim") or {}).get("ros__parameters") or {}
    topics = [] if sim.get("effort_groups") else [f"/ft_sensor/{frame}/wrench" for frame in sim.get("ft_frames") or []]
    if sim.get("publish_external_torques") and not sim.get("effort_groups"):
        topics.append("/external_joint_torques")
    for key, section in cfg.items():
        if isinstance(key, str) and split_key(key)[1] == "hic_controller":
            values = (section or {}).get("ros__parameters") or {}
            topics += [t for t in point_input_topics(key, values) if t not in topics]
    return topics


RUN_OUTPUTS = ("/clock", "/joint_states")  # the simulator's, published from step 0
ARM_OUTPUTS = ("effort_controller/commands", "ft_sensor/wrench", "hic_controller/status")  # each arm's, from step 0
ARM_INPUTS = ("hic_controller/target_pose", "hic_controller/target_twist", "hic_controller/joint_targets",
              "hic_controller/wrench_feedforward")  # each arm's, whenever someone sends them


def recorder_topics(ctrls: list[str], disturbances: list[str], extra: list[str] = ()) -> str:
    """The recorder's ``topics`` for a run with these controllers and disturbances (every arm's topics)."""
    topics = [*RUN_OUTPUTS, "/parameter_events", "/robot_description", *extra]
    for key in (*ctrls, *disturbances):
        pre = prefix(key)
        if key in ctrls:
            topics += [f"{pre}/{t}" for t in (*ARM_OUTPUTS, *ARM_INPUTS)]
        else:
            topics.append(f"{pre}/external_wrench")
    return "topics:=" + repr(list(dict.fromkeys(topics)))


def first_sample_topics(ctrls: list[str]) -> list[str]:
    """The topics of a lockstep run that nobody publishes before the simulator's step 0 (which waits for the
    recorder): the simulator's clock and state, each arm's measured wrench, commands and status. (A disturbance
    on the wall clock publishes before step 0: not one of them.)"""
    return list(dict.fromkeys([*RUN_OUTPUTS, *(f"{prefix(key)}/{t}" for key in ctrls for t in ARM_OUTPUTS)]))


def print_summary(s: RunSummary, code: int) -> None:
    print("== hic run summary ==")
    many = len(s.controllers) > 1
    for key, c in (s.controllers.items() if s.controllers else [("hic_controller", s)]):
        pre = f"  [{key}]" if many else ""
        print(f"{pre}  sim time reached      {c.sim_time:.3f} s   ({c.cycles} controller cycles seen)")
        if c.final_error:
            print(f"{pre}  end-effector error    final {[round(x * 1e3, 3) for x in c.final_error]} mm, "
                  f"largest |dX| {c.max_error * 1e3:.3f} mm")
        if c.max_motion:
            print(f"{pre}  largest joint motion  {[round(x, 4) for x in c.max_motion]} rad")
        if c.stop:
            print(f"{pre}  safe stop             at t = {c.stop_time:.3f} s ({c.stop_cause or 'stopped'}); "
                  f"{c.stop} at the end; after it: largest |joint velocity| {c.stop_max_speed:.3g} rad/s "
                  "(errors and motions above: the arm's, to the end)")
        if c.robot_periods:
            print(f"{pre}  robot periods         {c.robot_periods} of 1 ms on the robot's clock, {c.robot_missed} "
                  f"without a command in time ({100.0 * (1.0 - c.robot_missed / c.robot_periods):.2f} % answered)")
        if c.tank is not None:
            e, ea, a_s, a_a, acting = c.tank
            print(f"{pre}  passivity tank        at the end {e:.3g} J, the sub-task's {ea:.3g} J; "
                  + (f"scaling: the sub-task x{a_a:.3f}, the shaping x{a_s:.3f}" if acting else "not scaling"))
        print(f"{pre}  largest |Jbar^T tau_add| {c.max_leak:.3g} N·m")
        print(f"{pre}  faults seen           {', '.join(sorted(c.faults)) or 'none'}")
    if s.data_lost:
        print(f"  recording             DATA LOST: {s.data_lost}")
    print(f"  result                {'ok' if code == 0 else f'FAILED (exit {code})'}")


def register(sub) -> None:
    p = sub.add_parser("run", help="start the nodes of CONFIG as separate processes and run")
    p.add_argument("config")
    p.add_argument("--duration", type=float, help="sim time to run [s] (overrides hic_sim.duration)")
    p.add_argument("-p", "--param", action="append", metavar="NODE.PARAM:=VALUE")
    p.add_argument("--bag", help="record the run into this bag folder")
    p.add_argument("--logdir", help="where the nodes' logs go (default log/run/<time>)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--domain", type=_domain, metavar="N|auto",
                   help="the ROS_DOMAIN_ID of this run (auto: a free one, printed)")
    p.add_argument("--view", action="store_true", help="start the live web view with the run (scripts/hic view)")
    p.add_argument("--view-port", type=int, default=8080, help="the view's port (default 8080)")
    p.add_argument("--view-host", default="127.0.0.1", help="the view's address (default 127.0.0.1)")
    p.add_argument("--one-process", action="store_true",
                   help="run the controller inside its robot's loop, one process (hic_robot): the same config")
    p.set_defaults(func=cmd_run)


def _domain(text: str) -> str:
    if text == "auto" or (text.isdigit() and 0 <= int(text) <= 232):
        return text
    raise argparse.ArgumentTypeError(f"'{text}' is not a ROS_DOMAIN_ID (0..232) or 'auto'")
