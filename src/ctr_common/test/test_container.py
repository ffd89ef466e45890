"""ctr_container's command line: which nodes, with which arguments, and what it refuses."""
from __future__ import annotations

import pytest

from ctr_common.container import ContainerError, split_nodes

pytestmark = pytest.mark.ros


def test_the_command_line_splits_into_nodes_with_their_own_ros_arguments():
    groups = split_nodes(['--node', 'haptic_sim', 'haptic_sim', '--ros-args', '--params-file',
                          'h.yaml', '--node', 'teleop', 'teleop', '--ros-args', '-r',
                          '__ns:=/robot_a', '--params-file', 't.yaml'])
    assert groups == [('haptic_sim', 'haptic_sim', ['--ros-args', '--params-file', 'h.yaml']),
                      ('teleop', 'teleop', ['--ros-args', '-r', '__ns:=/robot_a',
                                            '--params-file', 't.yaml'])]


@pytest.mark.parametrize('argv, message', [
    ([], 'expected --node first'),
    (['teleop'], 'expected --node first'),
    (['--node', 'teleop'], 'needs NAME and EXECUTABLE'),
    (['--node', 'teleop', '--ros-args'], 'NAME and EXECUTABLE expected'),
    (['--node', 'a', 'teleop', '--node', 'a', 'haptic_sim'], 'node names given twice: a'),
])
def test_a_malformed_command_line_is_refused_naming_what_is_wrong(argv, message):
    with pytest.raises(ContainerError, match=message):
        split_nodes(argv)
