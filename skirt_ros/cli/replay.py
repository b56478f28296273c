"""
Publish the recorded input topics of an MCAP log with their original timing.

Reads our logs and `ros2 bag record -s mcap` logs (a .mcap file or a bag directory).
Messages go out as recorded (CDR bytes, original header stamps), at log-time
intervals divided by --rate, with the QoS each topic was recorded with.
"""

import sys
import time

from skirt_ros.io import mcap_read
from skirt_ros.topics import absolute, CLOCK, CRANK_PRESSURE_BLOCK, INPUTS, STATUS

# The node's three inputs: a log holds the per-sample topics, the blocks, or both.
DEFAULT_TOPICS = tuple(absolute(name) for name in INPUTS + (CRANK_PRESSURE_BLOCK,))
NS_PER_S = 1_000_000_000
DEFAULT_CLOCK_HZ = 100.0
_SLEEP_SLICE_S = 0.05
# The writers stay this long after the last message: destroyed at once, they lost the
# log's last samples to the node about one replay in six (the inputs are best effort).
LINGER_S = 0.5
_UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'     # rmw's name of an endpoint whose node is not known yet


def add_arguments(parser):
    """Add the replay options to an argparse parser."""
    parser.add_argument('log', help='MCAP file or rosbag2 directory')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor (2 = twice as fast) [default 1]')
    parser.add_argument('--loop', action='store_true', help='start over at the end')
    parser.add_argument('--remap', action='append', default=[], metavar='/FROM:=/TO',
                        help='publish topic /FROM as /TO (repeatable)')
    parser.add_argument('--start', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of the log')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='play only S seconds of the log (after --start)')
    parser.add_argument('--topics', nargs='+', default=None,
                        help='recorded topics to publish [default: the engine inputs the '
                             f'log has messages on, of {", ".join(DEFAULT_TOPICS)}]')
    parser.add_argument('--clock', type=float, default=DEFAULT_CLOCK_HZ, metavar='HZ',
                        help=f'publish the log time on {CLOCK} (rosgraph_msgs/Clock) '
                             'at most HZ times per second of wall time, as ros2 bag play '
                             '--clock does, for nodes run with use_sim_time:=true; 0 = off '
                             f'[default {DEFAULT_CLOCK_HZ:g}]')
    parser.add_argument('--wait-subscribers', type=float, default=2.0, metavar='S',
                        help='wait up to S seconds for a subscriber on every topic')
    parser.add_argument('--delay', type=float, default=0.5, metavar='S',
                        help='then wait S seconds more, so that the subscribers match the '
                             'publishers too (DDS drops samples of unmatched writers)')
    parser.add_argument('--wait-for-node', type=float, default=10.0, metavar='S',
                        help='when a skirt_solver node subscribes, wait up to S seconds '
                             f'until its {STATUS} says that its readers hear every replayed '
                             'topic (0 = do not wait) [default 10]')


def parse_remaps(items):
    """['/a:=/b', ...] -> {'/a': '/b'}; ValueError on a malformed item."""
    remaps = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src.startswith('/') or not dst.startswith('/'):
            raise ValueError(f'--remap {item!r}: expected /from:=/to')
        remaps[src] = dst
    return remaps


def qos_from_record(profiles):
    """Return the rclpy QoSProfile for replaying a topic recorded with these offered profiles."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    reliability, durability, depth = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, 10
    if profiles:
        p = profiles[0]
        rel, dur = str(p.get('reliability', '')).lower(), str(p.get('durability', '')).lower()
        if rel in ('best_effort', '2'):
            reliability = ReliabilityPolicy.BEST_EFFORT
        if dur in ('transient_local', '1'):
            durability = DurabilityPolicy.TRANSIENT_LOCAL
        if int(p.get('depth', 0) or 0) > 0:
            depth = int(p['depth'])
    return QoSProfile(depth=depth, reliability=reliability, durability=durability)


def topics_to_play(path, recorded, topics=None):
    """
    Return the topics to replay of a log whose read_topics are recorded; ValueError if bad.

    None: the engine inputs the log has messages on (replay's default topics).
    """
    if topics is None:
        topics = [t for t in DEFAULT_TOPICS if t in recorded and recorded[t].message_count]
        if not topics:
            raise ValueError(f'{path}: no messages on the engine inputs {list(DEFAULT_TOPICS)} '
                             f'(recorded: {sorted(recorded)}); name others with --topics')
    missing = [t for t in topics if t not in recorded]
    if missing:
        raise ValueError(f'{path}: topics {missing} not in the log '
                         f'(recorded: {sorted(recorded)})')
    return list(topics)


class Replayer:
    """Publishes a log's messages from a node; `run()` blocks until done or shutdown."""

    def __init__(self, node, path, *, topics=None, rate=1.0, remaps=None,
                 start_s=0.0, duration_s=None, loop=False, clock_hz=0.0):
        if rate <= 0:
            raise ValueError(f'--rate {rate}: must be > 0')
        if start_s < 0 or (duration_s is not None and duration_s <= 0):
            raise ValueError('--start must be >= 0 and --duration > 0 [s]')
        self.node, self.path, self.rate, self.loop = node, path, float(rate), loop
        recorded = mcap_read.read_topics(path)
        self.topics = topics_to_play(path, recorded, topics)
        remaps = remaps or {}
        self.publishers = {}
        for topic in self.topics:
            info = recorded[topic]
            self.publishers[topic] = node.create_publisher(
                mcap_read.message_class(info.type_name), remaps.get(topic, topic),
                qos_from_record(info.qos_profiles))
        first = next(self._messages(None, None), None)  # log-time order: the earliest
        if first is None:
            raise ValueError(f'{path}: no messages on {self.topics}')
        self.start_ns = first.log_time_ns + int(round(start_s * NS_PER_S))
        self.end_ns = None if duration_s is None else \
            self.start_ns + int(round(duration_s * NS_PER_S))
        self.published = 0
        self.clock = None
        if clock_hz > 0:
            from rclpy.qos import QoSProfile
            from rosgraph_msgs.msg import Clock
            self.clock = ClockPublisher(node.create_publisher(Clock, CLOCK,
                                                              QoSProfile(depth=1)),
                                        1.0 / clock_hz)

    def _messages(self, start_ns, end_ns):
        return mcap_read.read_messages(self.path, self.topics, start_ns, end_ns)

    def wait_for_subscribers(self, timeout_s):
        """Wait until every publisher has a subscriber; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.node.context.ok():
            if all(p.get_subscription_count() > 0 for p in self.publishers.values()):
                return True
            time.sleep(0.01)
        return all(p.get_subscription_count() > 0 for p in self.publishers.values())

    def wait_for_node(self, timeout_s):
        """
        Wait until each skirt_solver that subscribes to our topics says it hears them.

        A writer matches a reader tens of ms (under load, over a second) before the
        reader matches the writer, and the best-effort samples in between are lost
        (node_status.py). The graph names the subscribers; a skirt_solver among them
        (by name, or by a status topic in its namespace) is waited for on its
        <namespace>/skirt/status. Returns 'heard', 'timeout', or 'no node' when every
        replayed topic has subscribers and none of them is a skirt_solver, 'no
        subscriber' when a topic still had none at the timeout.
        """
        from diagnostic_msgs.msg import DiagnosticStatus
        import rclpy
        from skirt_ros import node_status
        latest, subs = {}, {}
        deadline = time.monotonic() + timeout_s
        solvers = None
        try:
            while self.node.context.ok() and time.monotonic() < deadline:
                solvers = self._solver_status_topics()
                if solvers is not None and not solvers:
                    return 'no node'
                for name in solvers or ():
                    if name not in subs:
                        subs[name] = self.node.create_subscription(
                            DiagnosticStatus, name,
                            lambda msg, name=name: latest.__setitem__(name, msg),
                            node_status.STATUS_QOS)
                rclpy.spin_once(self.node, timeout_sec=0.02)
                if solvers and all(name in latest and node_status.inputs_matched(
                        latest[name], self._input_counts(latest[name])) for name in solvers):
                    return 'heard'
            return 'timeout' if solvers else 'no subscriber'
        finally:
            for sub in subs.values():
                self.node.destroy_subscription(sub)

    def _solver_status_topics(self):
        """
        Return the status topics of the skirt_solvers subscribed to our topics.

        None while a replayed topic has no subscriber yet, or one whose node is not yet
        known (DDS discovers an endpoint before the node that owns it).
        """
        from skirt_ros import node_status
        on_graph = {name for name, _ in self.node.get_topic_names_and_types()}
        found = set()
        for pub in self.publishers.values():
            infos = self.node.get_subscriptions_info_by_topic(pub.topic_name)
            if not infos or any(i.node_name == _UNKNOWN_NODE for i in infos):
                return None
            for info in infos:
                status = f"{info.node_namespace.rstrip('/')}/{STATUS}"
                if info.node_name == node_status.NODE_NAME or status in on_graph:
                    found.add(status)
        return found

    def _input_counts(self, status):
        """{replayed topic the status reports: publishers on the graph}, for inputs_matched."""
        from skirt_ros import node_status
        reported = node_status.status_values(status)
        return {pub.topic_name: self.node.count_publishers(pub.topic_name)
                for pub in self.publishers.values()
                if node_status.matched_key(pub.topic_name) in reported}

    def _sleep_until(self, t_s, wall0, log0_ns):
        """Sleep until monotonic t_s; the clock goes on meanwhile (wall0 ~ log0_ns)."""
        while self.node.context.ok():
            now = time.monotonic()
            left = t_s - now
            if left <= 0:
                return True
            if self.clock is not None:
                self.clock.tick(log0_ns + int((now - wall0) * self.rate * NS_PER_S))
            time.sleep(min(left, _SLEEP_SLICE_S, self.clock.period_s if self.clock else 1.0))
        return False

    def run(self):
        """Publish (looping if asked); return the number of messages published."""
        while True:
            wall0 = None    # set at the first message, after the log is opened
            last_ns = None
            if self.clock is not None:
                self.clock.last_ns = -1     # a loop starts the clock over
            for msg in self._messages(self.start_ns, self.end_ns):
                offset_s = (msg.log_time_ns - self.start_ns) / NS_PER_S / self.rate
                if wall0 is None:
                    wall0 = time.monotonic() - offset_s
                due = wall0 + offset_s
                if not self._sleep_until(due, wall0, self.start_ns):
                    return self.published
                if self.clock is not None:
                    self.clock.tick(msg.log_time_ns)
                self.publishers[msg.topic].publish(msg.data)
                self.published += 1
                last_ns = msg.log_time_ns
            if self.clock is not None and last_ns is not None:
                self.clock.tick(last_ns, force=True)   # the log's last time, not throttled
            if not self.loop or not self.node.context.ok():
                return self.published


class ClockPublisher:
    """Publishes rosgraph_msgs/Clock: a log time at most once per period_s of wall time."""

    def __init__(self, publisher, period_s):
        # Imported here, not at the first tick: that would delay the replay behind it.
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock

        self.publisher, self.period_s = publisher, period_s
        self._clock, self._time = Clock, Time
        self.last_wall = None
        self.last_ns = -1
        self.published = 0

    def tick(self, log_time_ns, force=False):
        """Publish log_time_ns if time moved forward and the period is over (or force)."""
        now = time.monotonic()
        throttled = (not force and self.last_wall is not None
                     and now - self.last_wall < self.period_s)
        if log_time_ns <= self.last_ns or throttled:
            return
        sec, nanosec = divmod(log_time_ns, NS_PER_S)
        self.publisher.publish(self._clock(clock=self._time(sec=sec, nanosec=nanosec)))
        self.last_wall, self.last_ns = now, log_time_ns
        self.published += 1


def check_arguments(args):
    """Validate the options against the log before any ROS setup; ValueError if bad."""
    remaps = parse_remaps(args.remap)
    if args.rate <= 0:
        raise ValueError(f'--rate {args.rate}: must be > 0')
    if args.start < 0 or (args.duration is not None and args.duration <= 0):
        raise ValueError('--start must be >= 0 and --duration > 0 [s]')
    if not 0 <= args.clock <= 10000:
        raise ValueError(f'--clock {args.clock}: must be 0 (off) to 10000 Hz')
    for name in ('wait_subscribers', 'delay', 'wait_for_node'):
        if not getattr(args, name) >= 0:    # NaN too
            raise ValueError(f'--{name.replace("_", "-")} {getattr(args, name)}: must be >= 0 [s]')
    args.topics = topics_to_play(args.log, mcap_read.read_topics(args.log), args.topics)
    return remaps


def run(args):
    """Entry point of `skirt replay`."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from skirt_ros import stop_signals

    try:
        remaps = check_arguments(args)
    except (ValueError, mcap_read.McapReadError) as exc:
        print(f'skirt replay: {exc}', file=sys.stderr)
        return 2
    stop_signals.init_rclpy()
    node = rclpy.create_node('skirt_replay')
    for line in mcap_read.unfinished_warnings(args.log):
        node.get_logger().warning(line)
    try:
        replayer = Replayer(node, args.log, topics=args.topics, rate=args.rate, remaps=remaps,
                            start_s=args.start, duration_s=args.duration, loop=args.loop,
                            clock_hz=args.clock)
        subscribed = replayer.wait_for_subscribers(args.wait_subscribers)
        heard = replayer.wait_for_node(args.wait_for_node) if args.wait_for_node > 0 else ''
        if heard == 'no subscriber' or not (subscribed or heard):
            node.get_logger().warning('not every topic has a subscriber; publishing anyway')
        elif heard == 'timeout':
            node.get_logger().warning(
                f'skirt_solver does not hear every replayed input after {args.wait_for_node:g} '
                's (its status); publishing anyway: it may lose the first samples')
        elif heard == 'heard':
            node.get_logger().info('skirt_solver hears every replayed input (its status)')
        time.sleep(args.delay)
        n = replayer.run()
        node.get_logger().info(f'published {n} messages from {args.log}')
        time.sleep(LINGER_S)
        return 0
    except (ValueError, mcap_read.McapReadError) as exc:
        print(f'skirt replay: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        stop_signals.ignore()
        node.destroy_node()
        rclpy.try_shutdown()
