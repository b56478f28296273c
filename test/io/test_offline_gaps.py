"""Offline runs take gaps in the input like the live node: no step across a gap."""

from skirt_ros.core.config import SimConfig
from skirt_ros.core.pressure_model import CylinderPressureModel
from skirt_ros.core.simulation import Simulation
from skirt_ros.io.offline import EngineSample, offline_steps

CONFIG = SimConfig.from_flat({'grid.n_axial': 10, 'grid.n_circumferential': 6})
NS_PER_DEG = 1e9 / 6000.0   # 1000 rpm


def test_a_300_deg_gap_offline_resumes_and_stays_bounded():
    # Issue 16: offline, the 300 deg gap left 428 of 431 later steps unconverged.
    pressure = CylinderPressureModel(CONFIG.engine, CONFIG.pressure_model)
    samples = []
    for d in [d for d in range(0, 1441) if not 400 < d <= 700]:
        t = 10**9 + round(d * NS_PER_DEG)
        samples.append(EngineSample('pressure', t, t,
                                    pressure_pa=float(pressure.pressure_pa(d % 720))))
        samples.append(EngineSample('crank', t, t, angle_deg=float(d % 720), speed_rpm=1000.0))
    steps = list(offline_steps(Simulation(CONFIG), samples))
    angles = [request.crank_angle_deg for _, request, _, _ in steps]
    assert angles[80:82] == [400.0, 705.0] and len(steps) == 81 + 148
    clearance = CONFIG.piston.radial_clearance_m
    for _, request, result, _ in steps:
        assert result.converged, request.crank_angle_deg
        assert abs(result.eccentricity_top_m) < 2 * clearance
        assert abs(result.eccentricity_bottom_m) < 2 * clearance
    # cycle 0 closes at the gap, cycle 1 (705-715 deg) at the wrap; cycle 2 is whole
    assert [s.cycle for _, _, _, s in steps if s is not None] == [0, 1, 2]
