"""
QoS of the skirt_solver node's output topics (the publishers, and the MCAP log's record).

/skirt/state and /skirt/film are reliable and volatile with a writer history of
OUTPUT_DEPTH samples. A reliable writer with KEEP_LAST history drops a sample from its
history when DEPTH newer ones follow, acknowledged or not; the solver publishes in bursts
(it catches up after a slow step or a queue of steps), so with depth 10 a default rclpy
subscriber (reliable, depth 10) that is briefly slower than the burst loses states. With
OUTPUT_DEPTH the writer keeps about one engine cycle (144 steps) for repair: see
README "Running the node" for the measured figures.

/skirt/cycle is reliable and transient local: a subscriber that joins late (a plotter,
the demo) still gets the last CYCLE_DEPTH summaries. A volatile subscriber is compatible.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

OUTPUT_DEPTH = 200
CYCLE_DEPTH = 100

OUTPUT_QOS = QoSProfile(depth=OUTPUT_DEPTH, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
CYCLE_QOS = QoSProfile(depth=CYCLE_DEPTH, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE)
