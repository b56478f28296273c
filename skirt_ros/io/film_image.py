"""
Film fields as sensor_msgs/Image, for the standard viewers (Foxglove, RViz, rqt_image_view).

One 32FC1 image per field in the field's SI unit (m, Pa, -), so a viewer's colour
scale and pixel read-out show the physical value: row r is the axial position r from
the skirt top (axial_position_m of skirt/film), column c the angle theta_rad[c]
(the thrust land, then the anti-thrust land), as in the FilmField arrays.
"""

import array

import numpy as np
from sensor_msgs.msg import Image

from skirt_ros.core.results import FIELD_ARRAY_NAMES

ENCODING = '32FC1'


def field_image(values, stamp, frame_id=''):
    """Return one (n_axial, n_circumferential) field as a little-endian 32FC1 Image."""
    values = np.ascontiguousarray(values, dtype='<f4')
    if values.ndim != 2:
        raise ValueError(f'field_image: expected a 2-D field, got shape {values.shape}')
    height, width = values.shape
    msg = Image(height=height, width=width, encoding=ENCODING, is_bigendian=0,
                step=4 * width)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.data = array.array('B', values.tobytes())   # the setter's fast path
    return msg


def film_images(result, stamp, frame_id=''):
    """Return {field name: Image} of a StepResult's film fields."""
    return {name: field_image(getattr(result, name), stamp, frame_id)
            for name in FIELD_ARRAY_NAMES}


def image_to_array(msg):
    """Return a 32FC1 Image's pixels as an (height, width) float32 array."""
    if msg.encoding != ENCODING:
        raise ValueError(f'image_to_array: encoding {msg.encoding!r}, expected {ENCODING}')
    dtype = '>f4' if msg.is_bigendian else '<f4'
    rows = np.frombuffer(bytes(msg.data), dtype=np.uint8).reshape(msg.height, msg.step)
    return rows[:, :4 * msg.width].copy().view(dtype).astype(np.float32)
