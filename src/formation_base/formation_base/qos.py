"""The QoS profiles of the stack's topics (docs/interfaces.md, QoS).

State and command subscriptions are reliable, keep-last 10, volatile. Outputs are
published reliable and transient-local with a deep writer history: a listener that
matches a moment late (a recorder or monitor under load) still gets the first messages,
and a reliable keep-last writer does not drop samples a slow reader has not yet
acknowledged. Volatile subscriptions match both kinds of publisher.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SUBSCRIPTION_DEPTH = 10
OUTPUT_DEPTH = 100

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=OUTPUT_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock and latched status topics: the last value is what matters.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = LATCHED_QOS
# Visualisation: losing one is harmless.
MARKER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
# /diagnostics (deaths, restarts, the plant's watchdog): rare and each one matters, so
# reliable and kept for late joiners (a recorder that matches after the event).
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
