"""The one start-up check of every node (pp_common.ros_node) on real rclpy nodes: a bad
parameter or file raised while the node is built is one FATAL line and BadConfiguration."""

import pytest
import rclpy
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node

from pp_common.ros_node import (BadConfiguration, build_node, EXIT_BAD_CONFIGURATION,
                                start_up_checks, START_UP_ERRORS)


@pytest.fixture
def ros():
    rclpy.init()
    yield
    rclpy.try_shutdown()


class Logged:
    """A logger that keeps its FATAL lines."""

    def __init__(self):
        self.lines = []

    def fatal(self, line):
        self.lines.append(line)


class CheckedNode(Node):
    """Raises `error` inside its start-up check."""

    error = ValueError('parameter rig: rigs/x.yaml not found')

    def __init__(self):
        super().__init__('checked')
        self.logged = Logged()
        self.get_logger = lambda: self.logged
        type(self).built = self
        with start_up_checks(self):
            raise self.error


class SimNode(Node):
    """Raises outside any block of its own: `build_node` applies the check."""

    def __init__(self):
        super().__init__('sim')
        raise FileNotFoundError('bag /nowhere does not exist')


def test_a_bad_configuration_is_one_fatal_line(ros):
    with pytest.raises(BadConfiguration) as info:
        build_node(CheckedNode)
    assert CheckedNode.built.logged.lines == [
        'bad configuration: parameter rig: rigs/x.yaml not found']
    assert str(info.value) == CheckedNode.built.logged.lines[0]
    assert isinstance(info.value.__cause__, ValueError)


def test_an_error_outside_the_node_block_is_caught_by_the_builder(ros, monkeypatch):
    seen = {}

    class Logger:
        def fatal(self, line):
            seen['line'] = line

    def get_logger(name):
        seen['name'] = name
        return Logger()
    monkeypatch.setattr(rclpy.logging, 'get_logger', get_logger)
    with pytest.raises(BadConfiguration):
        build_node(SimNode)
    assert seen == {'name': 'sim', 'line': 'bad configuration: bag /nowhere does not exist'}


def test_rclpy_parameter_errors_and_files_are_start_up_errors(ros):
    CheckedNode.error = InvalidParameterTypeException(
        rclpy.parameter.Parameter('seed', value='abc'), 'INTEGER')
    try:
        with pytest.raises(BadConfiguration, match='seed'):
            build_node(CheckedNode)
    finally:
        CheckedNode.error = ValueError('parameter rig: rigs/x.yaml not found')
    assert OSError in START_UP_ERRORS and EXIT_BAD_CONFIGURATION == 2


def test_other_errors_are_no_configuration_errors(ros):
    class Broken(Node):
        def __init__(self):
            super().__init__('broken')
            raise KeyError('a bug, with its traceback')
    with pytest.raises(KeyError):
        build_node(Broken)
