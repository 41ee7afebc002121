"""Live targets through the controller's topics: a pose, a twist stream, joint targets by name, each through its
limiter."""

from __future__ import annotations

import time

import numpy as np

from hic_common.testing import wait_for

from ros_rig import NAMES, PAPER_Q0, drive_until_settled, stamp


def test_target_pose_goes_through_the_limiter_at_max_target_velocity(controller):
    """A target 0.1 m away on ~/target_pose: X_d (seen as ee_error = X - X_d with the arm held still)
    moves there at most at max_target_velocity (0.25 m/s default) and stops on it; a NaN target is refused."""
    from geometry_msgs.msg import PoseStamped

    controller.send(NAMES, PAPER_Q0, np.zeros(4))
    x0 = controller.ctl.ref.x_d.copy()
    pub = controller.publisher(PoseStamped, "/hic_controller/target_pose")
    offset = np.array([0.06, 0.08])  # |offset| = 0.1 m, not along an axis: the bound is on the speed's norm
    m = PoseStamped()
    m.pose.position.x, m.pose.position.y = float(x0[0] + offset[0]), float(x0[1] + offset[1])
    m.pose.orientation.w = 1.0
    pub.publish(m)
    wait_for(lambda: np.linalg.norm(controller.ctl.ctrl.pos.goal - x0) > 0.0, spin=controller.spin, what="the goal")
    out = drive_until_settled(controller, NAMES, PAPER_Q0, "target pose")
    t = np.array([stamp(s) for s in out])
    err = np.array([s.ee_error for s in out])
    speed = np.linalg.norm(np.diff(err, axis=0), axis=1) / np.diff(t)
    vmax = controller.ctl.values.max_target_velocity[0]
    assert speed.max() <= vmax * (1 + 1e-9), speed.max()
    assert speed.max() >= 0.9 * vmax  # it cruised: the bound, not a slow filter
    np.testing.assert_allclose(err[-1], -offset, atol=1e-9)  # on the goal, no overshoot left
    assert np.linalg.norm(err, axis=1).max() <= np.linalg.norm(offset) + 1e-9, np.linalg.norm(err, axis=1).max()

    bad = PoseStamped()
    bad.pose.position.x = float("nan")
    bad.pose.orientation.w = 1.0
    n = len(controller.got["status"])
    pub.publish(bad)
    wait_for(lambda: len(controller.got["status"]) > n, spin=controller.spin, what="the rejection status")
    st = controller.got["status"][-1]
    assert st.input_rejected and "target pose" in st.fault_message, st.fault_message
    st = controller.send(NAMES, PAPER_Q0, np.zeros(4))
    np.testing.assert_allclose(st.ee_error, -offset, atol=1e-9)  # the target stayed


def test_target_twist_stream_moves_the_target_and_stops_with_the_stream(controller):
    """~/target_twist at 0.1 m/s along y, one per cycle for 0.3 s: X_d moves along y at that speed; after the
    last twist it moves for at most target_twist_timeout (0.1 s) more, then rests; a NaN twist is refused."""
    from geometry_msgs.msg import TwistStamped

    controller.send(NAMES, PAPER_Q0, np.zeros(4))
    x0 = controller.ctl.ref.x_d.copy()
    pub = controller.publisher(TwistStamped, "/hic_controller/target_twist")
    tw = TwistStamped()
    tw.twist.linear.y = 0.1
    hold = controller.ctl.ctrl.options.target_twist_timeout
    t_first, stamps = time.monotonic(), []
    while time.monotonic() - t_first < 0.3:
        pub.publish(tw)
        stamps.append(stamp(controller.send(NAMES, PAPER_Q0, np.zeros(4))))
    span = time.monotonic() - t_first
    out = drive_until_settled(controller, NAMES, PAPER_Q0, "target twist")
    moved = controller.ctl.ref.x_d - x0
    # each twist holds for `hold` on the states' clock: a gap between two states longer than that (a stall of
    # a loaded machine) moves the goal by `hold` only; the first twist may land one cycle late
    held = np.minimum(np.diff(stamps)[1:], hold).sum()
    assert abs(moved[0]) < 1e-12 and 0.1 * (held - 0.05) <= moved[1] <= 0.1 * (span + hold + 0.05), (
        moved, held, span)
    err = np.array([s.ee_error for s in out])
    t = np.array([stamp(s) for s in out])
    # X_d follows the moving goal through the limiter: it may catch up on a lag faster than the twist, never
    # faster than max_target_velocity
    assert (np.linalg.norm(np.diff(err, axis=0), axis=1) / np.diff(t)).max() <= 0.25 * (1 + 1e-9)

    bad = TwistStamped()
    bad.twist.angular.z = float("inf")
    n = len(controller.got["status"])
    pub.publish(bad)
    wait_for(lambda: len(controller.got["status"]) > n, spin=controller.spin, what="the rejection status")
    st = controller.got["status"][-1]
    assert st.input_rejected and "target twist" in st.fault_message, st.fault_message


def test_joint_targets_move_theta_d_by_name_through_their_limiter(controller):
    """~/joint_targets naming one joint moves that joint's theta_d at most at max_joint_target_velocity,
    the others keep theirs; the law runs with the new theta_d; unknown names are refused."""
    from sensor_msgs.msg import JointState

    from hic_controller.law import Reference

    controller.send(NAMES, PAPER_Q0, np.zeros(4))
    pub = controller.publisher(JointState, "/hic_controller/joint_targets")
    pub.publish(JointState(name=["joint2"], position=[float(PAPER_Q0[1] + 0.2)]))
    wait_for(lambda: controller.ctl.ctrl.joint_goal[1] != PAPER_Q0[1], spin=controller.spin, what="the joint goal")
    q_d = []
    seen = False
    for _ in range(3000):
        st = controller.send(NAMES, PAPER_Q0, np.zeros(4))
        q_d.append((stamp(st), controller.ctl.ref.q_d.copy()))
        seen |= st.target_moving
        if seen and not st.target_moving:
            break
    t = np.array([a for a, _ in q_d])
    qd = np.array([b for _, b in q_d])
    expected = PAPER_Q0.copy()
    expected[1] += 0.2
    np.testing.assert_allclose(qd[-1], expected, atol=1e-12)
    np.testing.assert_allclose(qd[:, [0, 2, 3]], np.tile(PAPER_Q0[[0, 2, 3]], (len(qd), 1)), atol=1e-15)
    speed = np.abs(np.diff(qd[:, 1])) / np.diff(t)
    wmax = controller.ctl.values.max_joint_target_velocity
    assert speed.max() <= wmax * (1 + 1e-9), speed.max()  # never faster than the bound, whatever the step
    # and not much slower than the bounds allow: the ideal trapezoid takes d/wmax + wmax/amax (0.65 s here). The
    # states come on the wall clock, and a machine stall between two of them is one long step for the limiter,
    # which then brakes for that step's length (it never passes the goal): each stall may cost up to its length
    # twice, so the move ends within the trapezoid's time plus twice the longest interval between states
    amax = controller.ctl.values.max_joint_target_acceleration
    ideal = 0.2 / wmax + wmax / amax
    gap = float(np.diff(t).max())
    assert t[-1] - t[0] <= ideal + 2.0 * gap, (t[-1] - t[0], ideal, gap, speed)
    # the efforts are the law's with that theta_d (the same law, so to rounding)
    law = controller.ctl.law
    ref = Reference(x_d=controller.ctl.ref.x_d.copy(), q_d=expected)
    r = law.compute(PAPER_Q0, np.zeros(4), np.zeros(2), ref)
    np.testing.assert_allclose(controller.got["effort"][-1].data, r.tau, rtol=1e-9, atol=1e-9)
    assert abs(r.tau_add_star[1]) > 1.0  # the new theta_d really pulls (Kj 100 N·m/rad x 0.2 rad)

    n = len(controller.got["status"])
    pub.publish(JointState(name=["joint9"], position=[0.0]))
    wait_for(lambda: len(controller.got["status"]) > n, spin=controller.spin, what="the rejection status")
    st = controller.got["status"][-1]
    assert st.input_rejected and "joint9" in st.fault_message, st.fault_message
    np.testing.assert_allclose(controller.ctl.ctrl.joint_goal, expected, atol=1e-12)  # the goal stayed
