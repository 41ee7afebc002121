"""LeanExecutor: messages, timers, entities created later and parameter services, over real DDS."""

from __future__ import annotations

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
