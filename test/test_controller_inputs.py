"""The controller node's inputs through real topics: states by name, malformed ones refused, stale inputs, the
runaway latch, external joint torques for a point."""

from __future__ import annotations

import numpy as np
import pytest

from hic_common.testing import wait_for

from ros_rig import ELBOW, NAMES, PAPER_Q0


def test_joint_states_mapped_by_name_and_malformed_rejected(controller):
    q = PAPER_Q0 + 0.05
    v = np.array([0.1, -0.2, 0.3, -0.4])
    st = controller.send(NAMES, q, v)
    assert not st.input_rejected
    tau_ok = np.array(controller.got["effort"][-1].data)
    # the same state with the names in another order (and an extra joint) gives the same efforts
    order = [3, 1, 0, 2]
    st = controller.send([NAMES[i] for i in order] + ["gripper"], list(q[order]) + [0.0], list(v[order]) + [0.0])
    assert not st.input_rejected
    np.testing.assert_allclose(controller.got["effort"][-1].data, tau_ok, rtol=1e-9, atol=1e-9)

    n_eff = len(controller.got["effort"])
    for names, pos, vel, why in (
        (NAMES[:3], q[:3], v[:3], "lacks joints"),
        (NAMES, [q[0], float("nan"), q[2], q[3]], v, "NaN"),
        (NAMES, q[:3], v, "positions"),
        (NAMES, q, [], "velocities"),
    ):
        st = controller.send(names, pos, vel)
        assert st.input_rejected and why in st.fault_message, (why, st.fault_message)
    assert len(controller.got["effort"]) == n_eff  # nothing (and no NaN) was published for them
    assert all(np.isfinite(m.data).all() for m in controller.got["effort"])
    st = controller.send(NAMES, q, v)
    assert not st.input_rejected


def test_stale_input_zeroes_efforts(controller):
    controller.send(NAMES, PAPER_Q0, np.zeros(4))  # the reference: hold this
    controller.send(NAMES, PAPER_Q0 + 0.05, np.zeros(4))
    assert np.abs(controller.got["effort"][-1].data).max() > 1.0  # a real effort first
    wait_for(lambda: controller.got["status"][-1].input_stale, timeout=10, spin=controller.spin,
             what="the stale flag")
    assert not np.any(controller.got["effort"][-1].data)
    assert "input_timeout" in controller.got["status"][-1].fault_message


@pytest.mark.parametrize("controller", [{"max_effort_rate": [2000.0]}], indirect=True)
def test_stale_input_ramps_efforts_to_zero_at_the_rate_limit(controller):
    """With max_effort_rate, a fault's zero effort is a ramp (2 N·m per 1 ms wall-timer step), not a jump."""
    controller.send(NAMES, PAPER_Q0, np.zeros(4))
    for _ in range(200):  # the rate limit lets the efforts build up: 2 N·m per cycle
        controller.send(NAMES, PAPER_Q0 + 0.05, np.zeros(4))
    peak = np.abs(controller.got["effort"][-1].data).max()
    assert peak > 10.0
    n0 = len(controller.got["effort"])
    wait_for(lambda: not np.any(controller.got["effort"][-1].data), timeout=10, spin=controller.spin,
             what="the efforts ramped to zero")
    ramp = np.array([m.data for m in controller.got["effort"][n0 - 1:]])
    assert len(ramp) >= peak / 2.0  # one step per period, no jump
    assert np.abs(np.diff(ramp, axis=0)).max() <= 2.0 + 1e-9
    assert controller.got["status"][-1].input_stale


def test_runaway_latches_safe_stop(controller):
    st = controller.send(NAMES, PAPER_Q0, np.full(4, 80.0))
    assert st.runaway_stopped and st.safe_stop == "braking" and np.isfinite(st.safe_stop_since)
    assert np.all(np.array(controller.got["effort"][-1].data) < 0.0)  # the brake opposes the joints' motion
    st = controller.send(NAMES, PAPER_Q0, np.zeros(4))  # stays stopped; at rest where it stopped: held, no torque
    assert st.runaway_stopped and st.safe_stop == "holding" and not np.any(controller.got["effort"][-1].data)


@pytest.mark.parametrize("controller", [{"safe_stop": "zero"}], indirect=True)
def test_runaway_with_safe_stop_zero_latches_zero_efforts(controller):
    st = controller.send(NAMES, PAPER_Q0, np.full(4, 80.0))
    assert st.runaway_stopped and st.safe_stop == "zero"
    assert not np.any(controller.got["effort"][-1].data)
    st = controller.send(NAMES, PAPER_Q0, np.zeros(4))  # stays stopped
    assert st.runaway_stopped and not np.any(controller.got["effort"][-1].data)


@pytest.mark.parametrize("controller", [ELBOW], indirect=True)
def test_external_joint_torques_feed_the_elbow_point_and_malformed_ones_are_refused(controller):
    """point_force_source joint_torques: external_joint_torques by name drives the elbow's level (the efforts
    are the library controller's with that τ_ext), the status carries the point's fields; a message lacking a
    joint or holding NaN is refused with its reason, and the last good torques stay in use."""
    from sensor_msgs.msg import JointState

    from hic_common.model import load_robot
    from hic_controller.parameters import build_controller

    pub = controller.publisher(JointState, "/external_joint_torques")
    tau_ext = [1.5, -0.5, 0.0, 0.0]
    order = [2, 0, 3, 1]  # by name, in any order

    def torques():  # the input streams (older than input_timeout it is stale): one before each state
        before = controller.ctl.ages.points[0]
        pub.publish(JointState(name=[NAMES[i] for i in order], effort=[tau_ext[i] for i in order]))
        wait_for(lambda: controller.ctl.ages.points[0] != before, spin=controller.spin, what="the torques taken")

    torques()
    controller.send(NAMES, PAPER_Q0, np.zeros(4))
    q, v = PAPER_Q0 + 0.02, np.array([0.1, 0.0, -0.1, 0.0])
    torques()
    st = controller.send(NAMES, q, v)
    assert not st.input_rejected and list(st.point_names) == ["elbow"] and list(st.point_dims) == [2]
    ref = build_controller(load_robot("planar4"), {"robot": "planar4", "max_effort_rate": [],
                                                   **{k: (list(x) if isinstance(x, tuple) else x)
                                                      for k, x in ELBOW.items()}})
    ref.start(PAPER_Q0)
    ref.cycle(0.0, PAPER_Q0, np.zeros(4), np.zeros(6), tau_ext=np.array(tau_ext))
    c = ref.cycle(0.001, q, v, np.zeros(6), tau_ext=np.array(tau_ext))
    np.testing.assert_allclose(st.point_force, c.result.points.force, atol=1e-9)
    np.testing.assert_allclose(controller.got["effort"][-1].data, c.tau, atol=1e-6)
    assert np.abs(st.point_force).max() > 0.5 and np.abs(st.tau_points).max() > 0.01
    for msg, why in ((JointState(name=NAMES[:3], effort=[0.0] * 3), "missing"),
                     (JointState(name=NAMES, effort=[0.0, float("nan"), 0.0, 0.0]), "NaN")):
        n = len(controller.got["status"])
        pub.publish(msg)
        wait_for(lambda: any(s.input_rejected for s in controller.got["status"][n:]), spin=controller.spin,
                 what="the refusal")
        assert why in controller.got["status"][-1].fault_message
    assert controller.ctl.tau_ext.tolist() == tau_ext
    # the point's gains are live: a new stiffness is taken (the target held), a wrong length refused with the reason
    from rclpy.parameter import Parameter

    res = controller.ctl.set_parameters([Parameter("point_stiffness", value=[800.0, 800.0])])[0]
    assert res.successful, res.reason
    assert np.allclose(np.diag(controller.ctl.law.points[0].Kp), 800.0)
    res = controller.ctl.set_parameters([Parameter("point_stiffness", value=[800.0])])[0]
    assert not res.successful and "point_stiffness: expected 2 values" in res.reason
    torques()
    st = controller.send(NAMES, q, v)
    assert not st.input_rejected and np.allclose(np.diag(controller.ctl.law.points[0].Kp), 800.0)


def test_an_impedance_the_loop_cannot_render_is_refused_live_and_the_old_one_kept(controller):
    """ee_stiffness [1e308, 100] at 1 ms: no sampled loop renders it (K dt/2 < B needs K < 40,000 N/m with the
    paper's Be 20 N·s/m): the set is refused with the largest accepted value, the gains in use stay."""
    from rclpy.parameter import Parameter

    before = np.diag(controller.ctl.law.gains.Ke).tolist()
    res = controller.ctl.set_parameters([Parameter("ee_stiffness", value=[1e308, 100.0])])[0]
    assert not res.successful
    assert "cannot render" in res.reason and "ee_stiffness <= [4e+04, 100]" in res.reason, res.reason
    assert np.diag(controller.ctl.law.gains.Ke).tolist() == before
    res = controller.ctl.set_parameters([Parameter("ee_stiffness", value=[30_000.0, 100.0])])[0]
    assert res.successful, res.reason  # below the limit: taken
