"""The safety property on generated inputs (pp_racket.safety_property), and that its oracle
does catch a gate that lets goals through."""

import math

import pytest

import pp_racket.pipeline
import pp_racket.safety_property
from pp_racket.safety_property import config_valid, main, run
from pp_racket.workspace import STATUS_OK


@pytest.mark.parametrize('seed', [1, 2])
def test_no_generated_input_sequence_publishes_a_goal_outside_its_limits(seed):
    res = run(10_000, seed)
    assert res['violations'] == 0 and res['crashes'] == 0, res['examples']
    assert res['inputs'] >= 10_000
    # the property is exercised, not vacuous: goals of every kind, many of them accepted
    assert res['goals_checked'] > 2000 and res['accepted'] > 200
    assert res['mutants_accepted'] > 100 and res['configs_refused'] > 5


def test_the_same_seed_gives_the_same_figures():
    a, b = run(2000, 5), run(2000, 5)
    for key in ('inputs', 'goals_checked', 'accepted', 'violations'):
        assert a[key] == b[key]


def test_the_oracle_catches_a_gate_that_accepts_everything(monkeypatch):
    def open_gate(goal, workspace, now, frame_id='table', ball_radius=0.02):
        return STATUS_OK, ''
    monkeypatch.setattr(pp_racket.safety_property, 'gate', open_gate)
    res = run(3000, 3)
    assert res['violations'] > 0 and res['examples']


def test_the_oracle_catches_a_core_without_its_gate(monkeypatch):
    """The workspace check before the gate is not enough: a slow plan past its deadline
    or a plan the gate alone refuses would go out."""
    def open_gate(goal, workspace, now, frame_id='table', ball_radius=0.02):
        return STATUS_OK, ''
    monkeypatch.setattr(pp_racket.pipeline, 'gate', open_gate)
    monkeypatch.setattr(pp_racket.safety_property, 'MUTANTS', 0)
    res = run(20_000, 4)
    assert res['violations'] > 0, res


def test_the_oracles_reading_of_inconsistent_limits():
    good = dict(x_range=(-0.2, 0.8), y_range=(-0.9, 0.9), z_range=(0.0, 0.8),
                max_alpha_deg=75.0, max_beta_deg=75.0, max_racket_speed=8.0, lead_time=0.1,
                horizon=2.0, max_prediction_age=0.25)
    assert config_valid(good)
    for key, value in (('x_range', (0.8, -0.2)), ('horizon', 0.1), ('lead_time', math.nan),
                       ('max_alpha_deg', 91.0), ('max_prediction_age', 0.0)):
        assert not config_valid(dict(good, **{key: value})), key


def test_the_command_line(capsys):
    assert main(['500', '1']) == 0
    assert '"violations": 0' in capsys.readouterr().out
    assert main(['zero']) == 2 and main(['0']) == 2
    assert 'usage' in capsys.readouterr().err
