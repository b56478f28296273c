"""
How skirt_ros's processes stop: SIGINT and SIGTERM end the main thread's spin, which tears down.

rclpy's own handlers shut every context down from a separate C++ thread the moment a
signal arrives, while the main thread may still be publishing the node's last status
or closing its sinks; two nodes exited with SIGSEGV in that window in CI (stop 23).
Here rclpy installs none (SignalHandlerOptions.NO): both signals raise KeyboardInterrupt
in the main thread, which already stops the node, closes its log, destroys the node
and shuts the context down, in that order and in that one thread.
faulthandler prints every thread's stack should a process still crash.
"""

import faulthandler
import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _stop(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def init_rclpy(**kwargs):
    """rclpy.init(**kwargs) without rclpy's signal handlers, then install() ours."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    install()


def install():
    """SIGINT and SIGTERM raise KeyboardInterrupt in the main thread; a crash dumps stacks."""
    faulthandler.enable()
    for sig in STOP_SIGNALS:
        signal.signal(sig, _stop)


def ignore():
    """Ignore both signals: a second one must not interrupt the teardown already under way."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
