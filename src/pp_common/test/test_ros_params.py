"""Parameter helpers on a real rclpy node (no graph): descriptors, a dataclass as
parameters, and updates applied only after they were accepted."""

from dataclasses import dataclass, field
from typing import Tuple

import pytest
import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from pp_common.ros_params import (dataclass_from_values, declare_dataclass_parameters,
                                  descriptor, updated_dataclass, ValidatedParameters)


@dataclass(frozen=True)
class Cfg:
    gain: float = 1.0
    size: int = field(default=3, metadata={'doc': 'window size [samples]'})
    box: Tuple[int, int] = (1, 2)

    def __post_init__(self):
        if self.gain <= 0.0:
            raise ValueError('gain: must be > 0')


@dataclass(frozen=True)
class Ranged:
    rate: float = field(default=1.0, metadata={'doc': 'rate [Hz]', 'range': (0.5, 2.0)})
    depth: int = field(default=3, metadata={'range': (1, 9), 'read_only': False})
    box: Tuple[float, float] = field(default=(0.0, 1.0), metadata={'range': (-5.0, 5.0)})
    free: float = 0.25


@pytest.fixture
def node():
    rclpy.init()
    n = Node('params_test')
    yield n
    n.destroy_node()
    rclpy.try_shutdown()


def test_descriptor_ranges():
    d = descriptor('rate [Hz]', read_only=True, float_range=(0.5, 2.0))
    assert d.read_only and d.description == 'rate [Hz]'
    r = d.floating_point_range[0]
    assert (r.from_value, r.to_value, r.step) == (0.5, 2.0, 0.0)
    i = descriptor('n', int_range=(1, 9)).integer_range[0]
    assert (i.from_value, i.to_value, i.step) == (1, 9, 1)
    assert not descriptor('x').floating_point_range and not descriptor('x').integer_range


def test_a_dataclass_becomes_parameters(node):
    cfg = declare_dataclass_parameters(node, Cfg, 'core.')
    assert cfg == Cfg()
    assert node.get_parameter('core.box').value == [1, 2]
    desc = node.describe_parameters(['core.size', 'core.gain'])
    assert desc[0].description == 'window size [samples]' and 'gain' in desc[1].description
    new = updated_dataclass(cfg, [Parameter('core.gain', value=2.5),
                                  Parameter('other', value=1)], 'core.')
    assert new == Cfg(gain=2.5) and new.box == (1, 2)
    with pytest.raises(ValueError, match='gain: must be > 0'):
        updated_dataclass(cfg, [Parameter('core.gain', value=-1.0)], 'core.')
    # a value of the wrong type is a ValueError too (the node refuses it with the reason)
    with pytest.raises(ValueError, match='not supported'):
        dataclass_from_values(Cfg, {'gain': 'high'})
    assert dataclass_from_values(Cfg, {'box': [4, 5], 'unknown': 1}) == Cfg(box=(4, 5))


def test_a_dataclass_with_ranges_becomes_parameters_with_ranges(node):
    cfg = declare_dataclass_parameters(node, Ranged, 'r.', read_only=True,
                                       ranges={'free': (0.0, 1.0)}, docs={'free': 'a share'})
    assert cfg == Ranged()
    rate, depth, box, free = node.describe_parameters(['r.rate', 'r.depth', 'r.box', 'r.free'])
    r = rate.floating_point_range[0]
    assert (r.from_value, r.to_value, r.step) == (0.5, 2.0, 0.0) and not rate.integer_range
    i = depth.integer_range[0]
    assert (i.from_value, i.to_value, i.step) == (1, 9, 1) and not depth.floating_point_range
    assert box.floating_point_range[0].to_value == 5.0
    assert free.description == 'a share' and free.floating_point_range[0].to_value == 1.0
    assert rate.read_only and box.read_only and free.read_only and not depth.read_only
    assert not node.set_parameters([Parameter('r.depth', value=10)])[0].successful
    assert node.set_parameters([Parameter('r.depth', value=9)])[0].successful


def test_a_value_out_of_a_dataclass_range_is_refused_at_start():
    rclpy.init()
    try:
        n = Node('ranged_test', parameter_overrides=[Parameter('r.rate', value=3.0)])
        with pytest.raises(InvalidParameterValueException, match='r.rate'):
            declare_dataclass_parameters(n, Ranged, 'r.')
        n.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_updates_are_applied_only_after_acceptance(node):
    node.declare_parameter('gain', 1.0)
    node.declare_parameter('size', 3)
    seen = []

    def validate(params):
        for p in params:
            if p.name == 'gain' and p.value <= 0.0:
                raise ValueError(f'gain: must be > 0, got {p.value}')
        seen.append(('validated', [p.name for p in params]))
        return {p.name: p.value for p in params}

    def apply(change):
        # by now rclpy has stored the new values
        assert all(node.get_parameter(k).value == v for k, v in change.items())
        seen.append(('applied', change))

    ValidatedParameters(node, validate, apply)
    (res,) = node.set_parameters([Parameter('gain', value=-2.0)])
    assert not res.successful and res.reason == 'gain: must be > 0, got -2.0'
    assert node.get_parameter('gain').value == 1.0 and seen == []
    res = node.set_parameters_atomically([Parameter('gain', value=2.0),
                                          Parameter('size', value=5)])
    assert res.successful
    assert seen == [('validated', ['gain', 'size']), ('applied', {'gain': 2.0, 'size': 5})]
    res = node.set_parameters_atomically([Parameter('size', value=7),
                                          Parameter('gain', value=0.0)])
    assert not res.successful and node.get_parameter('size').value == 5
    assert len(seen) == 2
