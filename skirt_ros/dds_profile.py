"""
The Fast DDS profile of skirt_ros's processes: a shared-memory port deep enough for inputs.

Fast DDS drops a best-effort sample that finds the reader's shared-memory port full, and
the default port holds 512 samples: 43 ms of the 1 deg inputs at 1000 rpm. The packaged
config/fastdds_profiles.xml keeps the default transports with a port of 16384 samples
and a health check of 5 s (the default 1 s empties the port of a reader stalled longer).
It is used unless the environment names a profile of its own or another RMW.
"""

import os

PROFILE_FILE = 'fastdds_profiles.xml'
# Fast DDS 2.x reads the first, 3.x the second; a user's file under either name wins.
PROFILE_ENV = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
FAST_DDS_RMWS = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')


def use_packaged_profile(environ=os.environ):
    """
    Point Fast DDS at the packaged profile before rclpy.init; return the profile in use.

    Returns (path, whose): whose is 'skirt_ros', 'user' (the environment named one) or
    'none' (another RMW, or no packaged file found), path the file or ''.
    """
    from skirt_ros.io.config_file import default_config_dir
    named = _named_profile(environ)
    if named:
        return named, 'user'
    if environ.get('RMW_IMPLEMENTATION', FAST_DDS_RMWS[0]) not in FAST_DDS_RMWS:
        return '', 'none'
    path = default_config_dir() / PROFILE_FILE
    if not path.is_file():
        return '', 'none'
    for key in PROFILE_ENV:
        environ[key] = str(path)
    return str(path), 'skirt_ros'


def profile_in_use(environ=os.environ):
    """Name the profile file Fast DDS reads, for the node's start-up log."""
    return _named_profile(environ) or "none (Fast DDS's built-in transports)"


def _named_profile(environ):
    """Return the profile file the environment names ('' for none), first key first."""
    return next((environ[key] for key in PROFILE_ENV if environ.get(key)), '')
