"""
Rerun sink: StepResult / CycleSummary to Rerun timelines, plots, film images and a 3-D skirt.

Steps are buffered and sent as one Arrow record batch per batch of steps (rerun
splits it into one chunk per entity), so a step costs a few list appends plus its
share of the batch; benchmarks/bench_rerun.py measures it.
"""

import json
import operator
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from urllib.parse import quote
import uuid

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

from skirt_ros.core.results import CYCLE_SCALAR_NAMES, FIELD_ARRAY_NAMES, STATE_SCALAR_NAMES
from skirt_ros.io.rerun_blueprint import (
    CYCLE_LOG_PATH, CYCLE_ROOT, default_blueprint, FILM_ROOT, SKIRT_MESH_PATH, STATE_ROOT)

MODES = ('off', 'save', 'serve', 'connect', 'spawn')
CRANK_TIMELINE = 'crank_angle'   # cycle * 720 + crank_angle_deg, whole degrees
CYCLE_TIMELINE = 'cycle'
ROS_TIMELINE = 'ros_time'        # the step's ROS time, when the caller gives one
DEG_PER_CYCLE = 720
# Fixed colour ranges of the field images [field unit]; override with value_ranges=.
DEFAULT_VALUE_RANGES = {
    'film_thickness_m': (0.0, 60e-6),
    'hydrodynamic_pressure_pa': (0.0, 5e6),
    'fill_fraction': (0.0, 1.0),
    'contact_pressure_pa': (0.0, 10e6),
    'elastic_deformation_m': (-5e-6, 5e-6),
}
COLORMAPS = {
    'film_thickness_m': 'viridis',
    'hydrodynamic_pressure_pa': 'inferno',
    'fill_fraction': 'turbo',
    'contact_pressure_pa': 'magma',
    'elastic_deformation_m': 'cyantoyellow',
}
DEFAULT_SERVE = ('127.0.0.1', 9876, 9090)   # bind address, gRPC port, web viewer port
DEFAULT_CONNECT_URL = 'rerun+http://127.0.0.1:9876/proxy'
DEFAULT_SKIRT_RADIUS_M = 0.0415             # bore / 2 of config/skirt.yaml
_BYTES = pa.list_(pa.field('item', pa.uint8(), nullable=False))   # rerun's ImageBuffer
# Low-to-high pressure colours of the 3-D skirt (RGB 0-255), interpolated to 256 entries.
_MESH_COLOR_ANCHORS = np.array(
    [[20, 20, 90], [40, 90, 200], [60, 200, 200], [240, 230, 60], [220, 40, 30]], float)


def parse_serve_target(target):
    """Split 'HOST[:GRPC_PORT[:WEB_PORT]]' into (host, grpc_port, web_port); loopback default."""
    parts = (target or '').split(':')
    if len(parts) > 3:
        raise ValueError(f'rerun_target = {target!r}: expected HOST[:GRPC_PORT[:WEB_PORT]]')
    values = list(DEFAULT_SERVE)
    for i, part in enumerate(parts):
        if part:
            values[i] = part if i == 0 else int(part)
    return values[0], values[1], values[2]


def viewer_url(host, grpc_port, web_port):
    """URL of the served web viewer, connected to the served gRPC recording."""
    grpc_url = f'rerun+http://{host}:{grpc_port}/proxy'
    return f'http://{host}:{web_port}/?url={quote(grpc_url, safe="")}'


def rerun_cli_path():
    """Path of the rerun binary shipped in the rerun-sdk wheel (not the Python wrapper)."""
    import rerun_cli
    return os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun')


def wait_for_port(host, port, timeout_s=10.0):
    """Block until host:port accepts TCP connections; raise TimeoutError otherwise."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise TimeoutError(f'nothing listens on {host}:{port} after {timeout_s} s')
            time.sleep(0.05)


def check_port_free(host, port):
    """Raise OSError naming the port if host:port cannot be bound (rerun only logs that)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError as error:
            raise OSError(f'rerun serve: cannot bind {host}:{port}: {error.strerror}') from None


def crank_angle_index(cycle, crank_angle_deg):
    """Cumulative crank angle of the crank_angle timeline [whole deg]: cycle * 720 + angle."""
    return int(round(cycle * DEG_PER_CYCLE + crank_angle_deg))


def pressure_colors(pressure_pa, value_range):
    """Packed 0xRRGGBBAA colours of pressures on a fixed range (uint32, same shape)."""
    lo, hi = value_range
    index = np.clip((pressure_pa - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.intp)
    return _MESH_LUT[index]


def _index_field(name, arrow_type):
    return pa.field(name, arrow_type, metadata={'rerun:kind': 'index', 'rerun:index_name': name})


def _data_field(entity, archetype, component, component_type, arrow_type):
    """Arrow field of one component column, with the metadata rerun's chunks carry."""
    return pa.field(f'/{entity}:{archetype}:{component}', arrow_type, metadata={
        'rerun:kind': 'data', 'rerun:entity_path': f'/{entity}',
        'rerun:archetype': f'rerun.archetypes.{archetype}',
        'rerun:component': f'{archetype}:{component}',
        'rerun:component_type': f'rerun.components.{component_type}'})


def _one_list_per_row(values, n_rows, list_type=None):
    """Cut a flat arrow array into n_rows equal lists (one component batch per row)."""
    offsets = pa.array(np.arange(n_rows + 1, dtype=np.int32) * (len(values) // n_rows))
    return pa.ListArray.from_arrays(offsets, values, type=list_type)


def _make_lut():
    x = np.linspace(0.0, 1.0, 256)
    xp = np.linspace(0.0, 1.0, len(_MESH_COLOR_ANCHORS))
    rgb = np.stack([np.interp(x, xp, _MESH_COLOR_ANCHORS[:, k]) for k in range(3)], axis=1)
    rgb = rgb.round().astype(np.uint32)
    return (rgb[:, 0] << 24) | (rgb[:, 1] << 16) | (rgb[:, 2] << 8) | np.uint32(255)


_MESH_LUT = _make_lut()


class RerunSink:
    """Log solver steps and cycle summaries to one Rerun recording."""

    def __init__(self, recording, *, value_ranges=None, batch_steps=72, max_latency_s=0.1,
                 skirt_radius_m=DEFAULT_SKIRT_RADIUS_M, mesh=True, film_every_n_steps=1):
        """Wrap a RecordingStream whose sink is set; batch_steps steps go in one send."""
        self.recording = recording
        self.value_ranges = dict(DEFAULT_VALUE_RANGES)
        self.value_ranges.update(value_ranges or {})
        for name, (lo, hi) in self.value_ranges.items():
            if name not in DEFAULT_VALUE_RANGES or not lo < hi:
                raise ValueError(f'value_ranges[{name!r}] = ({lo}, {hi}): '
                                 f'needs a field of {FIELD_ARRAY_NAMES} and low < high')
        self.batch_steps = max(1, int(batch_steps))
        self.max_latency_s = max_latency_s
        self.skirt_radius_m = skirt_radius_m
        self.mesh = mesh
        self.film_every_n_steps = max(1, int(film_every_n_steps))
        self.viewer_url = None
        self.steps_logged = 0
        self._web_viewer = None      # rerun --serve-web child process (serve mode)
        self._remove_on_close = None
        self._get_scalars = operator.attrgetter(*STATE_SCALAR_NAMES)
        # Batch buffers: rows of (crank_angle, cycle, ros_time ns), scalars and fields.
        self._times = np.zeros((self.batch_steps, 3), np.int64)
        self._scalars = np.zeros((self.batch_steps, len(STATE_SCALAR_NAMES)))
        self._n_rows = 0
        self._has_ros_time = False
        self._grid_shape = None
        self._field_times = self._fields = None
        self._n_field_rows = 0
        self._first_row_time = None
        self._scalar_fields = [
            _data_field(f'{STATE_ROOT}/{n}', 'Scalars', 'scalars', 'Scalar',
                        pa.list_(pa.float64())) for n in STATE_SCALAR_NAMES]
        self._image_fields = [
            _data_field(f'{FILM_ROOT}/{n}', 'DepthImage', 'buffer', 'ImageBuffer',
                        pa.list_(_BYTES)) for n in FIELD_ARRAY_NAMES]
        self._mesh_field = _data_field(SKIRT_MESH_PATH, 'Mesh3D', 'vertex_colors', 'Color',
                                       pa.list_(pa.uint32()))
        self._log_static()

    @classmethod
    def from_mode(cls, mode, target='', *, application_id='skirt_ros', recording_id=None,
                  announce=print, **kwargs):
        """Sink for a `rerun` parameter (off | save | serve | connect | spawn); None for off."""
        if mode not in MODES:
            raise ValueError(f'rerun = {mode!r}: must be one of {", ".join(MODES)}')
        if mode == 'off':
            return None
        recording = rr.RecordingStream(application_id, recording_id=recording_id)
        web_viewer = url = None
        if mode == 'save':
            if not target:
                raise ValueError('rerun = save needs rerun_target = path of the .rrd file')
            recording.save(target)
        elif mode == 'connect':
            recording.connect_grpc(target or DEFAULT_CONNECT_URL)
        elif mode == 'spawn':
            recording.spawn()
        else:
            host, grpc_port, web_port = parse_serve_target(target)
            for port in (grpc_port, web_port):
                check_port_free(host, port)
            recording.set_sinks(rr.GrpcServerSink(bind_ip=host, port=grpc_port))
            web_viewer = serve_web_viewer(host, grpc_port, web_port)
            url = viewer_url(host, grpc_port, web_port)
            announce(f'Rerun web viewer: open {url}')
        sink = cls(recording, **kwargs)
        sink._web_viewer, sink.viewer_url = web_viewer, url
        return sink

    @classmethod
    def temporary_file(cls, **kwargs):
        """Sink saving to a fresh temporary .rrd that close() deletes (for benchmarks)."""
        fd, path = tempfile.mkstemp(suffix='.rrd', prefix='skirt_rerun_')
        os.close(fd)
        sink = cls.from_mode('save', path, **kwargs)
        sink._remove_on_close = path
        return sink

    def log_step(self, result, ros_time_ns=None):
        """Buffer one StepResult; send the batch when it is full or old enough."""
        has_ros_time = ros_time_ns is not None
        if self._n_rows and has_ros_time != self._has_ros_time:
            self.flush()   # a batch's rows share one set of timelines
        with_fields = (result.film_thickness_m.size > 0
                       and self.steps_logged % self.film_every_n_steps == 0)
        if with_fields and result.film_thickness_m.shape != self._grid_shape:
            self.flush()
            self._log_grid(result)
        i = self._n_rows
        if i == 0:
            self._first_row_time = time.monotonic()
            self._has_ros_time = has_ros_time
        times = self._times[i]
        times[0] = crank_angle_index(result.cycle, result.crank_angle_deg)
        times[1] = result.cycle
        times[2] = ros_time_ns if has_ros_time else 0
        self._scalars[i] = self._get_scalars(result)
        self._n_rows += 1
        if with_fields:
            j = self._n_field_rows
            self._field_times[j] = times
            for k, name in enumerate(FIELD_ARRAY_NAMES):
                self._fields[k, j] = getattr(result, name)   # float64 -> float32 copy
            self._n_field_rows += 1
        self.steps_logged += 1
        if (self._n_rows == self.batch_steps
                or time.monotonic() - self._first_row_time >= self.max_latency_s):
            self.flush()

    def log_cycle(self, summary):
        """Log one CycleSummary: points on the cycle timeline and a text line."""
        self.flush()
        rec = self.recording
        rec.set_time(CYCLE_TIMELINE, sequence=int(summary.cycle))
        rec.set_time(CRANK_TIMELINE, sequence=(int(summary.cycle) + 1) * DEG_PER_CYCLE)
        for name in CYCLE_SCALAR_NAMES:
            rec.log(f'{CYCLE_ROOT}/{name}', rr.Scalars(float(getattr(summary, name))))
        rec.log(CYCLE_LOG_PATH, rr.TextLog(cycle_text(summary), level='INFO'))

    def flush(self):
        """Send the buffered steps to the recording."""
        if self._n_rows:
            self._send_rows(self._n_rows)
        if self._n_field_rows:
            self._send_fields(self._n_field_rows)
        self._n_rows = self._n_field_rows = 0

    def close(self):
        """Flush, finish the recording (an .rrd gets its footer) and stop the web viewer."""
        self.flush()
        self.recording.flush()
        self.recording.disconnect()
        if self._web_viewer is not None:
            self._web_viewer.terminate()
            self._web_viewer.wait(timeout=10)
            shutil.rmtree(self._web_viewer.private_home, ignore_errors=True)
            self._web_viewer = None
        if self._remove_on_close and os.path.exists(self._remove_on_close):
            os.remove(self._remove_on_close)

    def _log_static(self):
        rec = self.recording
        rec.send_blueprint(default_blueprint(self.value_ranges, CRANK_TIMELINE))
        for name in STATE_SCALAR_NAMES:
            rec.log(f'{STATE_ROOT}/{name}', rr.SeriesLines(names=name), static=True)
        for name in CYCLE_SCALAR_NAMES:
            rec.log(f'{CYCLE_ROOT}/{name}', rr.SeriesPoints(names=name, marker_sizes=4.0),
                    static=True)

    def _index_columns(self, times):
        """Timeline fields and arrays of n buffered rows (ros_time only when they carry it)."""
        fields = [_index_field(CRANK_TIMELINE, pa.int64()),
                  _index_field(CYCLE_TIMELINE, pa.int64())]
        arrays = [pa.array(times[:, 0].copy()), pa.array(times[:, 1].copy())]   # own memory
        if self._has_ros_time:
            fields.append(_index_field(ROS_TIMELINE, pa.timestamp('ns')))
            arrays.append(pa.array(times[:, 2].astype('datetime64[ns]')))
        return fields, arrays

    def _send(self, fields, arrays):
        """Send one record batch; rerun splits it into one chunk per entity."""
        batch = pa.RecordBatch.from_arrays(arrays, schema=pa.schema(fields))
        self.recording.send_chunks(Chunk.from_record_batch(batch))

    def _send_rows(self, n):
        fields, arrays = self._index_columns(self._times[:n])
        values = self._scalars[:n].T.copy()   # one contiguous row per scalar
        fields += self._scalar_fields
        arrays += [_one_list_per_row(pa.array(v), n) for v in values]
        self._send(fields, arrays)

    def _send_fields(self, n):
        fields, arrays = self._index_columns(self._field_times[:n])
        for k in range(len(FIELD_ARRAY_NAMES)):
            flat = self._fields[k, :n].reshape(-1).view(np.uint8)
            arrays.append(_one_list_per_row(_one_list_per_row(pa.array(flat), n, _BYTES), n))
        fields += self._image_fields
        if self.mesh:
            k = FIELD_ARRAY_NAMES.index('hydrodynamic_pressure_pa')
            pressure = self._fields[k, :n].reshape(n, -1)[:, self._mesh_index]
            colors = pressure_colors(pressure, self.value_ranges['hydrodynamic_pressure_pa'])
            fields.append(self._mesh_field)
            arrays.append(_one_list_per_row(pa.array(colors.reshape(-1)), n))
        self._send(fields, arrays)
        # pa.array shares the numpy memory and rerun may still hold the chunk: new buffer.
        self._fields = np.empty_like(self._fields)

    def _log_grid(self, result):
        """Log the static image formats, ranges, axis labels and mesh geometry of a new grid."""
        rec = self.recording
        n_axial, n_circ = result.film_thickness_m.shape
        self._grid_shape = (n_axial, n_circ)
        self._field_times = np.zeros((self.batch_steps, 3), np.int64)
        self._fields = np.zeros((len(FIELD_ARRAY_NAMES), self.batch_steps, n_axial, n_circ),
                                np.float32)
        image_format = rr.components.ImageFormat(width=n_circ, height=n_axial,
                                                 channel_datatype='F32')
        labels = axis_labels(np.asarray(result.theta_rad), np.asarray(result.axial_position_m))
        for name in FIELD_ARRAY_NAMES:
            rec.log(f'{FILM_ROOT}/{name}', rr.DepthImage.from_fields(
                format=image_format, colormap=COLORMAPS[name], meter=1.0,
                depth_range=self.value_ranges[name]), static=True)
            rec.log(f'{FILM_ROOT}/{name}/axes', rr.Points2D(
                labels[0], labels=labels[1], radii=0.1, show_labels=True), static=True)
        if self.mesh:
            positions, triangles, self._mesh_index = skirt_mesh(
                np.asarray(result.theta_rad), np.asarray(result.axial_position_m),
                self.skirt_radius_m)
            rec.log(SKIRT_MESH_PATH, rr.Mesh3D(vertex_positions=positions,
                                               triangle_indices=triangles), static=True)


def serve_web_viewer(host, grpc_port, web_port, timeout_s=20.0):
    """Start `rerun --serve-web` bound to host, showing the gRPC server; return the process."""
    command = [rerun_cli_path(), '--serve-web', '--bind', host,
               '--web-viewer-port', str(web_port), f'rerun+http://{host}:{grpc_port}/proxy']
    home = tempfile.mkdtemp(prefix='skirt_rerun_cli_')
    process = subprocess.Popen(command, env=private_rerun_env(home),
                               stdout=subprocess.DEVNULL, stderr=sys.stderr)
    process.private_home = home   # removed by RerunSink.close()
    try:
        wait_for_port(host, web_port, timeout_s)
    except TimeoutError:
        process.terminate()
        shutil.rmtree(home, ignore_errors=True)
        raise
    return process


def private_rerun_env(home):
    """Environment for a rerun CLI child: its own config and data dirs, analytics off."""
    config, data = os.path.join(home, 'config'), os.path.join(home, 'data')
    path = os.path.join(config, 'rerun', 'analytics.json')
    os.makedirs(os.path.dirname(path))
    # The layout `rerun analytics disable` writes; rerun replaces a file it cannot read.
    with open(path, 'w') as f:
        json.dump({'analytics_enabled': False, 'analytics_id': uuid.uuid4().hex,
                   'metadata': {}, 'config_file_path': path,
                   'data_dir_path': os.path.join(data, 'rerun', 'analytics')}, f)
    return dict(os.environ, XDG_CONFIG_HOME=config, XDG_DATA_HOME=data)


def land_gaps(theta_rad):
    """Return the indices i where theta jumps from one land to the next (i to i + 1)."""
    step = np.diff(theta_rad)
    if step.size == 0:
        return step.astype(int)
    return np.flatnonzero(step > 1.5 * np.min(step))


def axis_labels(theta_rad, axial_position_m):
    """Label positions (just outside the image, pixel units) and texts of the theta and y axes."""
    n_circ, n_axial = len(theta_rad), len(axial_position_m)
    deg = np.degrees(theta_rad)
    positions = [(0.5, -1.0), (n_circ - 0.5, -1.0)]
    texts = [f'{deg[0]:.0f}', f'{deg[-1]:.0f}']
    for i in land_gaps(theta_rad):
        positions.append((i + 1.0, -1.0))
        texts.append(f'{deg[i]:.1f} | {deg[i + 1]:.1f}')
    positions += [(n_circ / 2, -0.25 * n_axial), (-1.0, 0.5), (-1.0, n_axial - 0.5)]
    texts += ['theta [deg] ->', f'{axial_position_m[0] * 1e3:.0f}',
              f'{axial_position_m[-1] * 1e3:.1f} axial [mm]']
    return np.array(positions), texts


def skirt_mesh(theta_rad, axial_position_m, radius_m):
    """Mirrored skirt surface: vertex positions, triangles and each vertex's flat field index."""
    gap = land_gaps(theta_rad)
    lands = np.split(np.arange(len(theta_rad)), gap + 1)
    n_axial = len(axial_position_m)
    positions, triangles, columns = [], [], []
    start = 0
    for side in (1.0, -1.0):             # theta and its mirror image about the thrust plane
        for land in lands:
            th = side * theta_rad[land]
            t, z = np.meshgrid(th, -axial_position_m)   # rows = axial, like the fields
            positions.append(np.stack([radius_m * np.cos(t), radius_m * np.sin(t), z], -1)
                             .reshape(-1, 3))
            columns.append((np.arange(n_axial)[:, None] * len(theta_rad) + land).ravel())
            w = len(land)
            i, j = np.meshgrid(np.arange(n_axial - 1), np.arange(w - 1), indexing='ij')
            a = (start + i * w + j).ravel()
            triangles += [np.stack([a, a + 1, a + w], 1), np.stack([a + 1, a + w + 1, a + w], 1)]
            start += n_axial * w
    return (np.concatenate(positions), np.concatenate(triangles).astype(np.uint32),
            np.concatenate(columns))


def cycle_text(summary):
    """One text line of a CycleSummary, with the message field names."""
    return (f'cycle {summary.cycle}: fmep_pa={summary.fmep_pa:.4g} '
            f'mean_power_loss_w={summary.mean_power_loss_w:.4g} '
            f'friction_work_j={summary.friction_work_j:.4g} '
            f'min_moft_m={summary.min_moft_m:.4g} at {summary.min_moft_crank_angle_deg:.1f} deg '
            f'max_hydrodynamic_pressure_pa={summary.max_hydrodynamic_pressure_pa:.4g} '
            f'max_contact_pressure_pa={summary.max_contact_pressure_pa:.4g} '
            f'periodic={summary.periodic} (residual {summary.periodic_residual:.3g})')
