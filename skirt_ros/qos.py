"""
QoS of the skirt_solver node's output topics (the publishers, and the MCAP log's record).

/skirt/state and /skirt/film are reliable and volatile with a writer history of
OUTPUT_DEPTH (200) samples, more than one engine cycle (144 steps). The solver publishes
in bursts (it catches up after a slow step). A reliable KEEP_LAST writer forgets a sample
once DEPTH newer ones follow, acknowledged or not, so with depth 10 even a deep
subscriber lost states in bursts (86 of 433 in one run of 3 cycles at real time); with
200 it lost none.

The subscriber's own depth bounds what it keeps while its executor is busy: a reader
with KEEP_LAST depth 10 (rclpy's default) drops its oldest untaken sample when an 11th
arrives, whatever the writer keeps. So subscribe with depth >= OUTPUT_DEPTH (use
OUTPUT_QOS) to lose no state; measured figures in README "Running the node".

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
