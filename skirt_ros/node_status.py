"""
The skirt_solver node's status on /skirt/status: the startup handshake.

DDS drops the best-effort samples a reader has not matched yet, and a writer's
get_subscription_count() turns true when the writer has matched the reader, which can
be tens of ms before the reader has matched the writer. So a producer cannot tell from
its own side that the node hears it. The node says so instead: it publishes a
diagnostic_msgs/DiagnosticStatus (reliable, transient local, depth 1: a late joiner gets
the latest) once it is ready (solver kernels loaded, input readers made) and again each
time its input readers match or lose a publisher. A producer starts once the status is
``ready`` and the node's readers have matched every publisher of both input topics.
"""

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from skirt_ros import topics

# Its name in the root namespace (logs, tests); nodes use the relative topics.STATUS.
STATUS_TOPIC = topics.absolute(topics.STATUS)
STATUS_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
NODE_NAME = 'skirt_solver'
READY, STOPPING = 'ready', 'stopping'


def matched_key(topic):
    """Return the status key of the publishers an input reader matched on topic."""
    return f'publishers_matched:{topic}'


def status_msg(state, matched, values=None):
    """
    Build the status: state (READY or STOPPING), matched {input topic: publishers matched}.

    values: further key/values (text) to report, e.g. the MCAP path.
    """
    pairs = {'state': state}
    pairs.update({matched_key(topic): str(n) for topic, n in matched.items()})
    pairs.update(values or {})
    level = DiagnosticStatus.OK if state == READY else DiagnosticStatus.WARN
    return DiagnosticStatus(level=level, name=f'{NODE_NAME}: status', message=state,
                            hardware_id=NODE_NAME,
                            values=[KeyValue(key=k, value=str(v)) for k, v in pairs.items()])


def status_values(msg):
    """Return a status message's key/values as a dict."""
    return {kv.key: kv.value for kv in msg.values}


def inputs_matched(msg, publisher_counts):
    """
    Tell whether the node is ready and hears every publisher of its input topics.

    publisher_counts: {input topic: publishers the producer sees on the graph (itself
    included)}. False for no status yet (None).
    """
    if msg is None:
        return False
    values = status_values(msg)
    if values.get('state') != READY:
        return False
    try:
        return all(int(values.get(matched_key(topic), '0')) >= n
                   for topic, n in publisher_counts.items())
    except ValueError:
        return False
