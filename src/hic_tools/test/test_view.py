"""The web view in a real browser: Debian's Chromium (headless, WebGL in software) driven by Playwright, against
a running system and against a bag."""

from __future__ import annotations

import io
import os
import pathlib
import re
import socket
import subprocess

import numpy as np
import pytest

from hic_common.testing import PYTHON, wait_for

ROOT = pathlib.Path(__file__).resolve().parents[3]
HIC = [PYTHON, "-m", "hic_tools.cli"]
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]
STATE = re.compile(r"state: t = ([0-9.]+) s, q = \[([^\]]*)\] rad")


@pytest.fixture(scope="module")
def chromium():
    """Headless Chromium through Playwright's own API with the distribution's browser (scripts/test installs
    Debian's chromium when it is missing and it runs as root; Playwright's browser download is not reachable)."""
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} is missing: scripts/test installs Debian's chromium as root (apt-get install "
                    "chromium); here it could not (not root, or no package registry)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


@pytest.fixture
def browser(chromium):
    """The module's Chromium, every page a test opened closed after it: a page left open renders on (WebGL in
    software) and starves the next test's nodes on these 2 cores."""
    yield chromium
    for context in list(chromium.contexts):
        context.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_view(tmp: pathlib.Path, *args: str) -> tuple[subprocess.Popen, str]:
    port = free_port()
    log = (tmp / f"view{port}.log").open("w")
    # 10 frames/s: the browser renders WebGL in software on these 2 cores, beside the running system
    proc = subprocess.Popen([*HIC, "view", *args, "--port", str(port), "--fps", "10"], stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"

    def up() -> bool:
        assert proc.poll() is None, (tmp / f"view{port}.log").read_text()
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0

    wait_for(up, timeout=60, what="the view's port")
    return proc, url


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def running(run: subprocess.Popen, log: pathlib.Path) -> bool:
    """The background run is still going (else fail with its log: a wait would only time out)."""
    if run.poll() is not None:
        raise AssertionError(f"the run ended (exit {run.returncode}) while the view waited: {log.read_text()[-2000:]}")
    return True


def end_run(run: subprocess.Popen) -> None:
    """Ctrl-C to a background hic run (it ends every node), killed if it does not end."""
    run.send_signal(2)
    try:
        run.wait(timeout=30)
    except subprocess.TimeoutExpired:
        run.kill()


def page_state(page) -> tuple[float, np.ndarray] | None:
    """The time and joint angles the page says it shows (its "state" line; read in one evaluation: the page
    redraws it up to 30 times a second)."""
    text = page.evaluate("""() => { for (const e of document.querySelectorAll('p, div, span')) {
        const t = e.textContent || ''; if (t.startsWith('state: t =') && e.children.length === 0) return t; }
        return null; }""")
    m = STATE.search(text or "")
    if m is None:
        return None
    return float(m.group(1)), np.array([float(x) for x in m.group(2).split(",")])


def field(page, label: str):
    """The input beside a panel label (viser breaks labels with <wbr>: matched on their text)."""
    return page.locator(f"xpath=//label[normalize-space(.)='{label}']/ancestor::div"
                        "[contains(@class,'mantine-Flex-root')][1]//input").first


def wait_answer(page, pattern: str, spin, log: pathlib.Path) -> None:
    """Wait for the tuning panel's answer; on a timeout say what the panel said instead, and the view's log."""
    try:
        wait_for(lambda: page.get_by_text(re.compile(pattern)).count() > 0, timeout=60, spin=spin,
                 what=f"the page's answer {pattern!r}")
    except AssertionError as exc:
        said = page.evaluate("""() => [...document.querySelectorAll('p')].map(e => e.textContent)
            .filter(t => /set|refused|sent|edited|applying|apply/.test(t || '')).join(' | ')""")
        raise AssertionError(f"{exc}; the panel says: {said!r}; the view's log: {log.read_text()[-3000:]}") from None


def click_apply(page, log: pathlib.Path) -> None:
    """Click the tuning panel's "apply changes"; if the page will not take the click, say why: viser makes its
    panel click-through while its websocket to the view is not connected (its DisconnectedGate), and the
    view's log is the other half."""
    from playwright.sync_api import Error as PlaywrightError

    try:
        page.get_by_text("apply changes").click()
    except PlaywrightError as exc:
        frozen = page.evaluate("""() => [...document.querySelectorAll('div')].some(
            d => d.style.pointerEvents === 'none' && d.style.opacity === '0.5')""")
        raise AssertionError(f"the panel took no click ({str(exc).splitlines()[0]}); viser's panel frozen as "
                             f"disconnected: {frozen}; the view's log: {log.read_text()[-3000:]}") from None


def open_page(browser, url: str):
    page = browser.new_page(viewport={"width": 1000, "height": 640})
    page.goto(url)
    wait_for(lambda: page_state(page) is not None, timeout=90, spin=lambda: page.wait_for_timeout(100),
             what="the page's first frame")
    return page


def shot(page) -> np.ndarray:
    from PIL import Image

    # (software WebGL on a loaded 2-core machine: a frame can take seconds)
    return np.asarray(Image.open(io.BytesIO(page.screenshot(timeout=120_000))).convert("L"), dtype=float)


def make_bag(tmp: pathlib.Path, config: str = "paper_4link.yaml", duration: float = 1.5, *params: str) -> pathlib.Path:
    bag = tmp / "bag"
    r = subprocess.run([*HIC, "run", str(ROOT / "config" / config), "--duration", str(duration), "--quiet",
                        "--bag", str(bag), "--logdir", str(tmp / "logs"), *params], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return bag


@pytest.mark.solo  # a real browser rendering in software
def test_bag_mode_scrubbing_shows_the_bags_state_at_that_time(browser, tmp_path):
    from hic_common.bag import read_messages
    from hic_common.msgutil import seconds

    bag = make_bag(tmp_path)
    proc, url = start_view(tmp_path, str(bag))
    try:
        page = open_page(browser, url)
        blank = browser.new_page(viewport={"width": 1000, "height": 640})
        blank.goto("about:blank")
        first = shot(page)
        assert np.abs(first - shot(blank)).mean() > 1.0  # the page draws something (on a light background)
        box = field(page, "go to time [s]")
        box.fill("1.0")
        box.press("Enter")
        wait_for(lambda: (s := page_state(page)) is not None and abs(s[0] - 1.0) < 1e-6, timeout=30,
                 spin=lambda: page.wait_for_timeout(100), what="the page at t = 1.0 s")
        t, q = page_state(page)
        states = [(seconds(m.header.stamp), np.array(m.position)) for _t, _ty, _lt, m in
                  read_messages(bag, ["/joint_states"])]
        at = [qq for tt, qq in states if tt <= 1.0 + 1e-9][-1]
        np.testing.assert_allclose(q, at, atol=1e-4)  # the page prints 4 decimals
        assert np.abs(at - states[0][1]).max() > 0.05  # and the arm had moved by then
        assert np.abs(shot(page) - first).mean() > 0.5  # the scrubbed frame is another picture
    finally:
        stop(proc)


@pytest.mark.solo  # a real browser rendering in software
def test_live_page_shows_the_arm_moving_and_tunes_the_controller(browser, tmp_path):
    # lockstep (a realtime loop beside a software-rendering browser on 2 cores can miss enough cycles to run
    # away before the page is up); the push waits (start_time far ahead) until the page is up
    run = subprocess.Popen([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "600", "--quiet",
                            "--logdir", str(tmp_path / "logs"), "-p", "hic_disturbance.start_time:=100000.0"],
                           stdout=(tmp_path / "run.log").open("w"), stderr=subprocess.STDOUT, start_new_session=True)
    proc = None
    try:
        proc, url = start_view(tmp_path, "--timeout", "60")
        page = open_page(browser, url)
        blank = browser.new_page(viewport={"width": 1000, "height": 640})
        blank.goto("about:blank")
        spin = lambda: page.wait_for_timeout(100)  # noqa: E731
        wait_for(lambda: running(run, tmp_path / "run.log") and (s := page_state(page)) is not None and s[0] > 0.5,
                 timeout=60, spin=spin,
                 what="sim time 0.5 s on the page")
        t_before, q_before = page_state(page)
        before = shot(page)
        assert np.abs(before - shot(blank)).mean() > 1.0
        push = t_before + 0.5  # now the step force: the paper's [-15, 15] N at the hand
        r = subprocess.run([*HIC, "param", "set", "hic_disturbance", "start_time", f"{push:.3f}"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        wait_for(lambda: page_state(page)[0] > push + 1.0, timeout=60, spin=spin, what="1 s after the push")
        # the arm moved under the step force (the page shows the newest status: wait for it, do not sample once)
        wait_for(lambda: np.abs(page_state(page)[1] - q_before).max() > 0.05, timeout=60, spin=spin,
                 what="the page's arm moving under the push")
        assert np.abs(shot(page) - before).mean() > 0.2  # and the picture with it

        # the tuning panel: ee_stiffness with its unit, set from the page through the parameter service
        assert page.get_by_text("ee_stiffness [N/m]").count() >= 1
        box = field(page, "ee_stiffness [N/m]")
        box.fill("[150, 150]")
        log = next(tmp_path.glob("view*.log"))
        click_apply(page, log)
        wait_answer(page, "ee_stiffness set", spin, log)
        r = subprocess.run([*HIC, "param", "get", "hic_controller", "ee_stiffness"], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 0 and "[150.0, 150.0]" in r.stdout, r.stdout + r.stderr
        # a refused value shows the controller's reason on the page, and the value stays
        box.fill("[-5, 100]")
        click_apply(page, log)
        wait_answer(page, "ee_stiffness refused", spin, log)
        text = page.evaluate("""() => { for (const e of document.querySelectorAll('p')) {
            if ((e.textContent || '').includes('ee_stiffness refused')) return e.textContent; } return ''; }""")
        assert "positive semi-definite" in text, text
        r = subprocess.run([*HIC, "param", "get", "hic_controller", "ee_stiffness"], capture_output=True, text=True,
                           timeout=60)
        assert "[150.0, 150.0]" in r.stdout
        # a change made elsewhere shows in the panel (/parameter_events)
        r = subprocess.run([*HIC, "param", "set", "hic_controller", "ee_damping", "[25, 25]"], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        damping = field(page, "ee_damping [N·s/m]")
        wait_for(lambda: damping.input_value() == "[25, 25]", timeout=30, spin=spin, what="the panel following")
    finally:
        if proc is not None:
            stop(proc)
        end_run(run)


def test_view_publishes_markers_for_rviz(tmp_path, rclpy_context):
    """/hic_controller/markers: the stiffness ellipsoid, the force arrow and the target, frame world."""
    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    # lockstep: a realtime run on a loaded machine can run away (missed cycles) before the view is up (measured
    # once: 18 controller cycles in 0.59 s, then the paper gains' runaway, and no status left to draw)
    run = subprocess.Popen([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "600", "--quiet",
                            "--logdir", str(tmp_path / "logs")],
                           stdout=(tmp_path / "run.log").open("w"), stderr=subprocess.STDOUT, start_new_session=True)
    proc = None
    node = Node("marker_listener", context=rclpy_context)
    got = []
    node.create_subscription(MarkerArray, "/hic_controller/markers", got.append, 10)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    try:
        proc, _url = start_view(tmp_path, "--timeout", "60")
        wait_for(lambda: running(run, tmp_path / "run.log") and any(len(m.markers) == 3 for m in got), timeout=90,
                 spin=lambda: ex.spin_once(timeout_sec=0.1),
                 what="a MarkerArray with the ellipsoid, the arrow and the target")
        m = next(m for m in got if len(m.markers) == 3)
        assert {x.header.frame_id for x in m.markers} == {"world"}
        assert [x.type for x in m.markers] == [2, 0, 2]  # SPHERE (ellipsoid), ARROW, SPHERE (target)
    finally:
        if proc is not None:
            stop(proc)
        end_run(run)
        ex.shutdown()
        node.destroy_node()


def test_a_bag_with_impedance_points_shows_each_point_as_it_was(tmp_path):
    """The elbow demo's run recorded (config/paper_elbow.yaml, lockstep over ROS): at t = 1 s the view's frame
    has the elbow 25 mm per axis from its target (F/Kp of the 10 N push), the push on it, rank 2 (no browser:
    the frame is what the page draws, test_view_scene draws one)."""
    from hic_tools.view.bags import BagSource

    fr = BagSource(make_bag(tmp_path, "paper_elbow.yaml", 1.2)).frame(1.0)
    (m,) = fr.points
    assert m.name == "elbow" and m.rank == 2
    np.testing.assert_allclose(m.position[:2] - m.target[:2], [0.025, -0.025], atol=5e-4)
    np.testing.assert_allclose(m.force, [10.0, -10.0, 0.0], atol=1e-9)


@pytest.mark.solo  # a real browser rendering in software
def test_live_page_follows_and_tunes_the_one_process_loop(browser, tmp_path):
    """hic view live on the one-process loop (hic_robot, realtime): the page draws the arm moving under the
    paper's push from the loop's ~/status_view, and its tuning panel sets the loop's own parameter.

    The loop runs at normal scheduling here (realtime_priority 0): on a two-core machine its SCHED_FIFO thread
    runs ahead of Chromium's software renderer and the page stalls (docs/view.md, "A page beside a realtime
    loop", has the numbers)."""
    run = subprocess.Popen([*HIC, "run", str(ROOT / "config" / "paper_4link.yaml"), "--duration", "600", "--quiet",
                            "--one-process", "--logdir", str(tmp_path / "logs"), "-p", "hic_sim.clock_mode:=realtime",
                            "-p", "hic_sim.realtime_priority:=0"],
                           stdout=(tmp_path / "run.log").open("w"), stderr=subprocess.STDOUT, start_new_session=True)
    proc = None
    try:
        proc, url = start_view(tmp_path, "--timeout", "60", "--controller", "hic_robot")
        page = open_page(browser, url)
        spin = lambda: page.wait_for_timeout(100)  # noqa: E731
        q0 = np.array([np.pi / 2, -np.pi / 4, -np.pi / 4, -np.pi / 4])  # the config's posture; the push at 0.1 s
        wait_for(lambda: running(run, tmp_path / "run.log") and (s := page_state(page)) is not None and s[0] > 1.0
                 and np.abs(s[1] - q0).max() > 0.05, timeout=90, spin=spin, what="the page's arm moving under the push")
        box = field(page, "ee_stiffness [N/m]")
        box.fill("[150, 150]")
        log = next(tmp_path.glob("view*.log"))
        click_apply(page, log)
        wait_answer(page, "ee_stiffness set", spin, log)
        r = subprocess.run([*HIC, "param", "get", "hic_robot", "ee_stiffness"], capture_output=True, text=True,
                           timeout=60)
        assert r.returncode == 0 and "[150.0, 150.0]" in r.stdout, r.stdout + r.stderr
    finally:
        if proc is not None:
            stop(proc)
        end_run(run)


def test_a_bag_of_a_tank_run_shows_the_tanks_level_and_when_it_scales(tmp_path):
    """A run with passivity tank at posture C (the guard off): before the push the view's frame says the tank is
    full and not scaling; after it, scaling, the sub-task's scale near 0 — what the page's "passivity tank" line
    shows (no browser: the frame is what the page draws). A run without the tank has no such line."""
    from hic_tools.view.bags import BagSource

    posture_c = "[1.5707963267948966, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966]"
    bag = make_bag(tmp_path, "paper_4link.yaml", 0.6, "-p", "hic_controller.passivity:=tank", "-p",
                   "hic_controller.stability_guard:=false", "-p", f"hic_sim.initial_positions:={posture_c}")
    src = BagSource(bag)
    before, after = src.frame(0.05).tank, src.frame(0.5).tank
    assert before is not None and not before.acting and before.energy == pytest.approx(10.0)
    assert after.acting and after.subtask_scale < 0.05 and "SCALING" in after.text()
    assert BagSource(make_bag(tmp_path / "none", "paper_4link.yaml", 0.3)).frame(0.2).tank is None
