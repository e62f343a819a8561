"""The virtual_gyro process's Fast DDS writer timing: when it applies, and what it sets."""

import os
import xml.etree.ElementTree as ElementTree

import pytest
from quat_ref_node.nodes.writer_timing import PROFILE_FILE, use_writer_timing

NAMESPACE = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


@pytest.mark.parametrize('middleware', [None, 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp'])
def test_the_profile_is_named_where_fast_dds_runs_unconfigured(tmp_path, middleware):
    """No profiles file named or in the working directory: the package's is named."""
    environment = {} if middleware is None else {'RMW_IMPLEMENTATION': middleware}
    assert use_writer_timing(environment, str(tmp_path)) == PROFILE_FILE
    assert environment['FASTRTPS_DEFAULT_PROFILES_FILE'] == PROFILE_FILE
    assert os.path.isfile(PROFILE_FILE)


@pytest.mark.parametrize('environment, working_file', [
    ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/somewhere/mine.xml'}, None),
    ({'FASTDDS_DEFAULT_PROFILES_FILE': '/somewhere/mine.xml'}, None),
    ({}, 'DEFAULT_FASTRTPS_PROFILES.xml'),
    ({}, 'DEFAULT_FASTDDS_PROFILES.xml'),
    ({'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}, None),
], ids=['fastrtps variable', 'fastdds variable', 'fastrtps file', 'fastdds file', 'cyclone'])
def test_the_users_configuration_is_left_alone(tmp_path, environment, working_file):
    """A profiles file the user gives, or another middleware: nothing is set."""
    if working_file:
        (tmp_path / working_file).write_text('<dds/>')
    before = dict(environment)
    assert use_writer_timing(environment, str(tmp_path)) is None
    assert environment == before


def test_the_profile_sets_writer_times_only():
    """A default writer profile: a 5 ms heartbeat, repairs at once, and no QoS policy."""
    root = ElementTree.parse(PROFILE_FILE).getroot()
    writers = root.findall('dds:profiles/dds:data_writer', NAMESPACE)
    assert [writer.get('is_default_profile') for writer in writers] == ['true']
    writer = writers[0]
    assert [child.tag.split('}')[1] for child in writer] == ['times']

    def duration_ns(name: str) -> int:
        element = writer.find(f'dds:times/dds:{name}', NAMESPACE)
        return (int(element.find('dds:sec', NAMESPACE).text) * 1_000_000_000
                + int(element.find('dds:nanosec', NAMESPACE).text))
    assert duration_ns('heartbeatPeriod') == 5_000_000
    assert duration_ns('nackResponseDelay') == 0
