"""
The package's QoS: publish reliable, subscribe best effort, so every pair of ends matches.

A reliable subscription does not match a best-effort publisher, and a default
create_subscription(..., 10) is reliable, as are RViz's displays and most controllers. A
reliable keep-last publisher is matched by subscribers of both kinds and never blocks (the
oldest sample is overwritten). Subscriptions are best effort, which any publisher matches.
Every publisher takes ROS 2's standard overrides, parameters
qos_overrides.<topic>.publisher.{reliability,history,depth}.
"""
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.qos_overriding_options import QoSOverridingOptions

PUBLISHER_DEPTH = 10
PUBLISHER_QOS = QoSProfile(depth=PUBLISHER_DEPTH, history=HistoryPolicy.KEEP_LAST,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
# A late subscriber still gets the last message (the payload in force, the URDF).
LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Depth for the jitter to survive, not the mean rate: while the executor thread stalls (a
# garbage collection, a busy neighbour on the same cores) the middleware keeps receiving
# into this history, and what overflows it is lost. A 20 ms stall at 1 kHz is 20 messages;
# this keeps STALL at the fastest gauge rate benchmarked (scripts/bench_estimator.py), as a
# stall on a loaded machine seldom comes alone and catching up takes time too.
MAX_RATE = 3000.0   # Hz
STALL = 0.1         # s
SUBSCRIPTION_DEPTH = int(MAX_RATE * STALL)
SUBSCRIPTION_QOS = QoSProfile(depth=SUBSCRIPTION_DEPTH, history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.BEST_EFFORT,
                              durability=DurabilityPolicy.VOLATILE)


def create_publisher(node, message_type, topic, qos=PUBLISHER_QOS):
    """Create a publisher whose reliability, history and depth the user can override."""
    return node.create_publisher(
        message_type, topic, qos,
        qos_overriding_options=QoSOverridingOptions.with_default_policies())
