"""Contact in a real run: `hic run config/panda_table_push.yaml` (hic_sim on the MuJoCo engine, the controller and the
disturbance as always, over DDS in lockstep). The 20 N push presses the hand onto the table 1 cm below: the table
stops it there, and the hand's F/T sensor reads push and reaction together, exactly what the impedance's spring
holds (-Ke_z x the hand's displacement). A scene the run cannot have is refused before anything moves."""

from __future__ import annotations

import pathlib
import subprocess

import numpy as np
import pytest
import yaml

from hic_common.testing import PYTHON, domain_env

ROOT = pathlib.Path(__file__).resolve().parents[1]
HIC = [PYTHON, "-m", "hic_tools.cli"]
CONFIG = ROOT / "config" / "panda_table_push.yaml"
SLIDE = ROOT / "config" / "panda_table.yaml"


def stamp(m) -> float:
    return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec


def test_the_table_stops_the_pushed_hand_and_its_sensor_reads_the_springs_force(tmp_path):
    from hic_common.bag import read_messages
    from hic_common.model import load_robot

    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(CONFIG), "--quiet", "--bag", str(bag), "--logdir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "MuJoCo implicitfast, 1 scene objects" in (tmp_path / "logs" / "hic_sim.log").read_text()
    q = [(stamp(m), np.array(m.position)) for *_, m in read_messages(bag, ["/joint_states"])]
    ft = [(stamp(m), np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]))
          for *_, m in read_messages(bag, ["/ft_sensor/wrench"])]
    robot = load_robot("panda")
    z0 = robot.frame_pose(q[0][1])[0][2]
    late = [robot.frame_pose(x)[0][2] - z0 for t, x in q if t >= 1.5]  # [m] the hand's height change, at rest
    dz = float(np.mean(late))
    cfg = yaml.safe_load(CONFIG.read_text())
    Kz = cfg["hic_controller"]["ros__parameters"]["ee_stiffness"][2]
    push = cfg["hic_disturbance"]["ros__parameters"]["force"][2]
    assert -0.0105 < dz < -0.0095, dz  # on the table 1 cm down (free, the push would take it 20 N / Kz = 5 cm)
    assert np.ptp(late) < 1e-5, np.ptp(late)  # at rest
    F = np.mean([f for t, f in ft if t >= 1.5], axis=0)
    np.testing.assert_allclose(F[2], Kz * dz, rtol=0.01)  # push + reaction = what the spring holds
    assert F[2] > push  # the table answers the push (the sensor alone would read the 20 N)
    assert np.linalg.norm(F[:2]) < 0.05 * abs(F[2]), F


@pytest.fixture(scope="module")
def table_demo(tmp_path_factory) -> tuple[pathlib.Path, subprocess.CompletedProcess]:
    """``hic demo --contact`` once, for the config's whole 8 s: config/panda_table.yaml as ``hic run`` with a bag in
    each mode (table_impedance, table_hic), and the figure; the slide test reads the same bags. Lockstep is
    deterministic step for step, so these are the runs each test would start on its own."""
    out = tmp_path_factory.mktemp("table_demo")
    r = subprocess.run([*HIC, "demo", "--contact", "--out", str(out)], capture_output=True, text=True, timeout=900,
                       cwd=ROOT, env=domain_env())
    return out, r


def _slide(table_demo, mode: str) -> dict:
    """config/panda_table.yaml in ``mode`` (a real lockstep run with its bag, the demo's): the hand's displacement
    from its start [m] and the sensor's force [N] against time, the joints at the slide's start and end."""
    from hic_common.bag import read_messages
    from hic_common.model import load_robot

    out, r = table_demo
    assert r.returncode == 0, r.stdout + r.stderr
    bag = out / f"table_{mode}"
    q = [(stamp(m), np.array(m.position)) for *_, m in read_messages(bag, ["/joint_states"])]
    ft = [(stamp(m), np.array([m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]))
          for *_, m in read_messages(bag, ["/ft_sensor/wrench"])]
    robot = load_robot("panda")
    p0 = robot.frame_pose(q[0][1])[0]
    t = np.array([s for s, _ in q])
    from hic_tools.bags.plot import load_run, nullspace_path

    return dict(t=t, p=np.array([robot.frame_pose(x)[0] - p0 for _, x in q]), tf=np.array([s for s, _ in ft]),
                f=np.array([f for _, f in ft]), q_slide=q[int(np.searchsorted(t, 2.0))][1], q_end=q[-1][1],
                null_path=nullspace_path(load_run(bag)))


def test_pressed_2_cm_into_the_table_and_slid_20_cm_the_hand_keeps_to_the_surface(table_demo):
    """The scripted target (target_schedule), the table a soft pad (contact_impedance): at rest the sensor reads
    Ke_z x (target depth - the hand's penetration) within 5 %, no lateral force; sliding, its 20 ms mean stays
    within 10 % of that, the hand on the surface within 2 mm, dragging friction (mu x the normal force) behind it
    and ending short of the target by friction's lag; in both modes. Printed, not asserted: the joints' motion
    over the slide (the task needs it) and the null-space path (on this soft pad nothing stirs the posture the task
    leaves in either mode: both about 0.017 rad; on a stiff table HIC holds it and impedance mode does not, asserted
    offline in src/hic_sim/test/test_mujoco_contact.py; docs/contact.md)."""
    cfg = yaml.safe_load(SLIDE.read_text())
    ctrl = cfg["hic_controller"]["ros__parameters"]
    Kz = ctrl["ee_stiffness"][2]
    target_z = float(ctrl["target_schedule"][0].split("offset: [")[1].split("]")[0].split(",")[2])  # -0.03 m
    runs = {mode: _slide(table_demo, mode) for mode in ("hic", "impedance")}
    for mode, r in runs.items():
        t, p, tf, f = r["t"], r["p"], r["tf"], r["f"]
        rest, moving = (t > 1.5) & (t < 2.0), (t > 2.2) & (t < 6.0)
        frest, fmoving = (tf > 1.5) & (tf < 2.0), (tf > 2.2) & (tf < 6.0)
        z_rest = p[rest, 2].mean()
        assert -0.0125 < z_rest < -0.0100, (mode, z_rest)  # on the table, 1 cm below its start, ~1 mm into the pad
        normal = f[frest, 2].mean()
        np.testing.assert_allclose(normal, Kz * (z_rest - target_z), rtol=0.05, err_msg=mode)  # ~8 N
        assert np.abs(f[frest, :2]).max() < 0.05 * normal, (mode, f[frest, :2])
        assert np.abs(p[moving, 2] - z_rest).max() < 0.002, mode  # on the surface within 2 mm
        assert 0.18 < p[-1, 1] < 0.2, (mode, p[-1, 1])  # slid its 20 cm but for friction's lag
        drag = -f[fmoving, 1].mean()  # friction against the motion (+y)
        assert 0.8 * 0.5 * normal < drag < 1.2 * 0.5 * normal, (mode, drag, normal)  # mu = 0.5
        mean20 = np.convolve(f[fmoving, 2], np.ones(20) / 20, mode="valid")  # the sensor read at 50 Hz
        assert 0.9 * normal < mean20.min() and mean20.max() < 1.1 * normal, (mode, mean20.min(), mean20.max())
    drift = {mode: np.round(np.abs(r["q_end"] - r["q_slide"]), 3).tolist() for mode, r in runs.items()}
    print("joint drift over the slide [rad]:", drift)
    print("null-space path over the run [rad]:", {mode: round(r["null_path"], 4) for mode, r in runs.items()})


def _refused(tmp_path, edit, *extra: str) -> subprocess.CompletedProcess:
    cfg = yaml.safe_load(CONFIG.read_text())
    edit(cfg["hic_sim"]["ros__parameters"])
    path = tmp_path / "scene.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return subprocess.run([*HIC, "run", str(path), *extra, "--quiet", "--logdir", str(tmp_path / "logs")],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("how", [[], ["--one-process"]], ids=["dds", "one_process"])
def test_an_arm_inside_the_table_at_the_start_is_refused_naming_it(tmp_path, how):
    def raise_table(p):  # its top 5 mm above the fingertips
        p["scene_objects"] = [p["scene_objects"][0].replace("0.44737", "0.46237")]

    r = _refused(tmp_path, raise_table, *how)
    out = r.stdout + r.stderr
    assert r.returncode == 2, out
    assert "the arm starts inside the scene: 'table' overlaps panda_" in out and "by 5.0 mm" in out, out
    assert "Traceback" not in out, out


def test_a_scene_on_the_pinocchio_engine_is_refused(tmp_path):
    r = _refused(tmp_path, lambda p: p.update(engine="pinocchio"))
    out = r.stdout + r.stderr
    assert r.returncode == 2 and "scene_objects: the scene needs engine: mujoco" in out, out
    assert "Traceback" not in out, out


def test_a_wall_stops_the_paper_arms_hand_and_takes_all_of_the_push_but_the_springs(tmp_path):
    """config/paper_wall.yaml: the paper's push [-15, 15] N into a frictionless wall 2 cm along -x."""
    from hic_common.bag import read_messages

    cfg_path = ROOT / "config" / "paper_wall.yaml"
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(cfg_path), "--quiet", "--bag", str(bag), "--logdir", str(tmp_path / "logs")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    cfg = yaml.safe_load(cfg_path.read_text())
    K = np.array(cfg["hic_controller"]["ros__parameters"]["ee_stiffness"])
    push = np.array(cfg["hic_disturbance"]["ros__parameters"]["force"][:2])
    status = [(stamp(m), np.array(m.ee_error)) for *_, m in read_messages(bag, ["/hic_controller/status"])]
    ft = [(stamp(m), np.array([m.wrench.force.x, m.wrench.force.y]))
          for *_, m in read_messages(bag, ["/ft_sensor/wrench"])]
    dX = np.mean([e for t, e in status if t >= 1.5], axis=0)
    F = np.mean([f for t, f in ft if t >= 1.5], axis=0)
    assert -0.0205 < dX[0] < -0.0195, dX  # stopped at the wall (free, the push would take it 15 cm)
    np.testing.assert_allclose(F[0], K[0] * dX[0], rtol=0.01)  # the spring's share; the wall takes the rest
    np.testing.assert_allclose(F[1], push[1], rtol=1e-3)  # frictionless: all of the push along the wall
    assert dX[1] > 0.1, dX  # and the hand goes on along it, towards push / K = 0.15 m


def test_demo_contact_writes_both_bags_and_a_figure_with_the_hands_contact_force(table_demo, tmp_path):
    from hic_tools.bags.plot import load_run, plot_runs

    out, r = table_demo
    assert r.returncode == 0, r.stdout + r.stderr
    assert "the Panda pressing 2 cm into a table" in r.stdout
    runs = [load_run(out / name) for name in ("table_impedance", "table_hic")]
    assert [run.mode for run in runs] == ["impedance", "hic"]
    assert all([o.name for o in run.scene] == ["table"] for run in runs)
    for run in runs:  # pressed: the sensor reads the spring's Ke_z x (depth - penetration) by 1.5 s, both modes
        rest = (run.t > 1.5) & (run.t < 2.0)
        z0 = run.robot.frame_pose(run.q[0])[0][2]
        dz = np.mean([run.robot.frame_pose(q)[0][2] - z0 for q in run.q[rest]])  # [m] below the start
        np.testing.assert_allclose(run.sensed[rest, 2].mean(), 400.0 * (dz + 0.03), rtol=0.01)
    assert (out / "table_figures.png").stat().st_size > 10_000
    titles = plot_runs(runs, tmp_path / "again.png")
    assert "(e) the hand's F/T sensor: contact with table" in titles


# the table as a mesh (its 8 corners, inline: MuJoCo takes their convex hull): what a CAD export gives
_CORNERS = " ".join(f"{x} {y} {z}" for x in (-0.25, 0.25) for y in (-0.4, 0.4) for z in (-0.02, 0.02))
TABLE_XML = (f"<mujoco model='room'><asset><mesh name='slab' vertex='{_CORNERS}'/></asset><worldbody>"
             "<body name='desk' pos='0.5 0 0.44737'><geom name='top' type='mesh' mesh='slab' "
             "friction='0.5 0.005 0.0001'/></body></worldbody></mujoco>")


@pytest.mark.parametrize("how", [[], ["--one-process"]], ids=["dds", "one_process"])
def test_a_table_from_a_scene_file_stops_the_pushed_hand_and_its_contacts_name_it(tmp_path, how):
    """config/panda_table_push.yaml with its table given as an MJCF scene_file instead of scene_objects (the same
    box, as a mesh): 0.4 s with a bag, both ways. The contact points name the file's geom (scene/top), and the
    hand's sensor reads the table holding the push as with scene_objects. hic plot draws the sensor's row for it
    though the view cannot draw a mesh (and says so)."""
    from hic_common.bag import read_messages
    from hic_common.msgutil import contacts_arrays
    from hic_tools.bags.plot import load_run

    (tmp_path / "room.xml").write_text(TABLE_XML)
    cfg = yaml.safe_load(CONFIG.read_text())
    sim = cfg["hic_sim"]["ros__parameters"]
    del sim["scene_objects"]
    sim["scene_file"] = str(tmp_path / "room.xml")
    path = tmp_path / "room.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    bag = tmp_path / "bag"
    r = subprocess.run([*HIC, "run", str(path), *how, "--quiet", "--duration", "0.4", "--bag", str(bag),
                        "--logdir", str(tmp_path / "logs")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    listed = [m for *_, m in read_messages(bag, ["/contacts"])]
    touching = [m for m in listed if len(m.links)]
    assert touching and {o for m in touching for o in m.objects} == {"scene/top"}, [tuple(m.objects) for m in listed]
    points, forces = contacts_arrays(touching[-1])
    np.testing.assert_allclose(points[:, 2], 0.44737 + 0.02, atol=2e-3)  # on the file's table top
    fz = [m.wrench.force.z for *_, m in read_messages(bag, ["/ft_sensor/wrench"])]
    # push and reaction together: what the spring holds, -Ke_z x the hand's 1 cm (-4.011 N with scene_objects)
    assert -4.2 < fz[-1] < -3.8, fz[-1]
    run = load_run(bag, "hic_robot" if how else "hic_controller")
    assert run.scene == () and any("scene/top (mesh)" in line for line in run.scene_notes), run.scene_notes
    assert run.sensed is not None and run.sensed[-1, 2] == pytest.approx(fz[-1], abs=1e-9), run.sensed


def test_a_scene_file_with_a_moving_body_is_refused_before_anything_runs(tmp_path):
    (tmp_path / "cart.xml").write_text("<mujoco><worldbody><body name='cart'><joint name='wheel' type='hinge'/>"
                                       "<geom type='sphere' size='0.1' pos='2 0 0'/></body></worldbody></mujoco>")
    r = _refused(tmp_path, lambda p: p.update(scene_file=str(tmp_path / "cart.xml")))
    out = r.stdout + r.stderr
    assert r.returncode == 2 and "scene_file" in out and "['wheel'] is a joint" in out, out
    assert "Traceback" not in out, out
