"""The packaged Fast DDS profile: what it sets, and when a node uses it."""

from xml.etree import ElementTree

from skirt_ros import dds_profile
from skirt_ros.io.config_file import default_config_dir

NS = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def test_profile_keeps_both_default_transports_with_a_deep_shared_memory_port():
    root = ElementTree.parse(default_config_dir() / dds_profile.PROFILE_FILE).getroot()
    transports = {d.findtext('p:transport_id', namespaces=NS): d
                  for d in root.iterfind('p:transport_descriptors/p:transport_descriptor', NS)}
    participant = root.find('p:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    used = [t.text for t in participant.iterfind('p:rtps/p:userTransports/p:transport_id', NS)]
    # Shared memory for this host, UDPv4 for a bench on another machine.
    assert sorted(transports[t].findtext('p:type', namespaces=NS) for t in used) == [
        'SHM', 'UDPv4']
    shm = next(transports[t] for t in used
               if transports[t].findtext('p:type', namespaces=NS) == 'SHM')
    port = int(shm.findtext('p:port_queue_capacity', namespaces=NS))
    # 1 deg samples on two topics at 1000 rpm: 12000 per s; the default port is 512.
    assert port / 12000.0 >= 1.0 > 512 / 12000.0
    # A writer's segment holds the samples queued in its readers' ports: 256 bytes each
    # (a CrankAngle sample is 60).
    assert int(shm.findtext('p:segment_size', namespaces=NS)) >= port * 256
    # A reader stalled past the health check loses its port's backlog: the check outlasts
    # the port at 1000 rpm, and Fast DDS's default of 1 s.
    check_s = int(shm.findtext('p:healthy_check_timeout_ms', namespaces=NS)) / 1000.0
    assert check_s >= port / 12000.0 and check_s > 1.0


def test_a_users_profile_or_another_rmw_is_left_alone():
    env = {}
    path, whose = dds_profile.use_packaged_profile(env)
    assert whose == 'skirt_ros' and path.endswith(dds_profile.PROFILE_FILE)
    assert all(env[k] == path for k in dds_profile.PROFILE_ENV)
    assert dds_profile.profile_in_use(env) == path
    for key in dds_profile.PROFILE_ENV:
        env = {key: '/etc/bench.xml'}
        assert dds_profile.use_packaged_profile(env) == ('/etc/bench.xml', 'user')
        assert env == {key: '/etc/bench.xml'}
    env = {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert dds_profile.use_packaged_profile(env) == ('', 'none')
    assert env == {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}
    assert 'none' in dds_profile.profile_in_use(env)
