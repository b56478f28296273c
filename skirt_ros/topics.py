"""
Topic names of skirt_ros: the one place that defines them.

The bench and solver topics are relative, so a node's namespace moves all of them
(``-r __ns:=/cyl1`` gives /cyl1/engine/crank_angle, /cyl1/skirt/state, ...): one
namespace per cylinder of a multi-cylinder bench. /diagnostics and /clock stay
absolute, as the ROS conventions want them (one aggregator, one clock).
Logs (MCAP) and the offline runner use the absolute names in a namespace, which
``absolute`` gives.
"""

CRANK_ANGLE = 'engine/crank_angle'
CYLINDER_PRESSURE = 'engine/cylinder_pressure'
# skirt_msgs/CrankPressureBlock: the same samples in blocks (combustion-analyser style).
CRANK_PRESSURE_BLOCK = 'engine/crank_pressure_block'
STATE = 'skirt/state'
FILM = 'skirt/film'
CYCLE = 'skirt/cycle'
# diagnostic_msgs/DiagnosticStatus of the node, transient local: the startup handshake.
STATUS = 'skirt/status'
# sensor_msgs/Image of each film field: skirt/film_image/<field name of FilmField>.
FILM_IMAGE_ROOT = 'skirt/film_image'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'

INPUTS = (CRANK_ANGLE, CYLINDER_PRESSURE)
OUTPUTS = (STATE, FILM, CYCLE)


def absolute(name, namespace='/'):
    """Fully qualified name of a topic in a namespace ('/' = the root namespace)."""
    if name.startswith('/'):
        return name
    return namespace.rstrip('/') + '/' + name


def film_image(field):
    """Relative topic of one film field's sensor_msgs/Image (field: a FilmField array)."""
    return f'{FILM_IMAGE_ROOT}/{field}'
