"""LeanExecutor: messages, timers, entities created later and parameter services, over real DDS."""

from __future__ import annotations

import rclpy.duration
import rclpy.executors
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from hic_common.executor import LeanExecutor
from hic_common.testing import wait_for


def test_lean_executor_delivers_messages_runs_timers_and_answers_services(rclpy_context):
    node = Node("lean_under_test", context=rclpy_context)
    node.declare_parameter("gain", 2.5)
    got, late, ticks = [], [], []
    node.create_subscription(Float64MultiArray, "/lean_test/a", lambda m: got.append(list(m.data)), 10)

    def tick():
        ticks.append(1)
        if len(ticks) == 3:  # a subscription created from a timer (as hic_recorder does)
            node.create_subscription(Float64MultiArray, "/lean_test/b", lambda m: late.append(list(m.data)), 10)

    node.create_timer(0.01, tick)
    lean = LeanExecutor(node)

    peer = Node("lean_peer", context=rclpy_context)
    pub_a = peer.create_publisher(Float64MultiArray, "/lean_test/a", 10)
    pub_b = peer.create_publisher(Float64MultiArray, "/lean_test/b", 10)
    client = peer.create_client(GetParameters, "/lean_under_test/get_parameters")
    other = rclpy.executors.SingleThreadedExecutor(context=rclpy_context)
    other.add_node(peer)

    def spin():
        lean.spin_once(0.01)
        other.spin_once(timeout_sec=0.0)

    wait_for(lambda: pub_a.get_subscription_count() > 0, spin=spin, what="subscription a to match")
    for i in range(5):
        pub_a.publish(Float64MultiArray(data=[float(i)]))
    wait_for(lambda: len(got) == 5, spin=spin, what="five messages")
    assert got == [[0.0], [1.0], [2.0], [3.0], [4.0]]
    wait_for(lambda: len(ticks) >= 3 and pub_b.get_subscription_count() > 0, spin=spin,
             what="the timer to run and its subscription to match")
    pub_b.publish(Float64MultiArray(data=[7.0]))
    wait_for(lambda: late == [[7.0]], spin=spin, what="a message on the subscription created later")

    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(GetParameters.Request(names=["gain"]))
    wait_for(future.done, spin=spin, what="the parameter service to answer")
    assert future.result().values[0].double_value == 2.5


def test_take_all_hands_every_waiting_message_on_in_publication_order_across_topics(rclpy_context):
    """take_all (the recorder's): messages interleaved on two topics while the node does not spin come out of one
    wake-up all together, in the order they were published, not topic by topic."""
    node = Node("lean_take_all", context=rclpy_context)
    got = []
    for topic in ("a", "b"):
        node.create_subscription(Float64MultiArray, f"/lean_all/{topic}",
                                 lambda m, topic=topic: got.append((topic, m.data[0])), 100)
    lean = LeanExecutor(node, take_all=True)
    peer = Node("lean_all_peer", context=rclpy_context)
    pubs = {t: peer.create_publisher(Float64MultiArray, f"/lean_all/{t}", 100) for t in ("a", "b")}
    wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), spin=lambda: lean.spin_once(0.01),
             what="both subscriptions to match")
    sent = [("a" if i % 3 else "b", float(i)) for i in range(30)]
    for topic, x in sent:
        pubs[topic].publish(Float64MultiArray(data=[x]))
    assert got == []  # nothing taken before a spin
    # every sample has reached the node's readers (reliable, on one host) once the writers see them acknowledged
    wait_for(lambda: all(p.wait_for_all_acked(rclpy.duration.Duration(seconds=0.01)) for p in pubs.values()),
             what="the samples to arrive")
    lean.spin_once(0.5)
    assert got == sent  # all 30 in one wake-up, publication order kept across the two topics
