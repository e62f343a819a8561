"""
Each model declares its parameters once; the node's table and every check use those rows.

The model classes carry their rows (name, default, range, unit, meaning); the node's table
(``quat_ref_node.parameters``) is composed from them, and :func:`resolve` hands the model it
built to every caller in :class:`GyroConfig`.
"""

import inspect
import math

import numpy
import pytest
from quat_ref_node.core import compute_block, make_model, MODELS, ParameterError, Timebase
from quat_ref_node.core.motion.models import GRAVITY, model_parameter_names
from quat_ref_node.parameters import PARAMETERS, resolve, SPECS

MODEL_ROWS = [(model, row) for model in MODELS.values() for row in model.parameter_table]


def defaults_of(model) -> dict:
    """
    Return the defaults of a model's rows, by name.

    :param model: the model class.
    """
    return {row.name: row.default for row in model.parameter_table}


@pytest.mark.parametrize('model', list(MODELS.values()), ids=list(MODELS))
def test_the_rows_are_the_constructor_parameters_in_order(model):
    """Names in constructor order; a constructor default equals its row's default."""
    signature = inspect.signature(model.__init__).parameters
    names = [name for name in signature if name != 'self']
    assert [row.name for row in model.parameter_table] == names
    assert model_parameter_names(model.name) == names
    for row in model.parameter_table:
        if signature[row.name].default is not inspect.Parameter.empty:
            assert signature[row.name].default == row.default
        assert row.minimum <= row.default <= row.maximum and row.description


def test_the_node_table_takes_names_defaults_and_ranges_from_the_core():
    """Every model row and gravity are rows of the node's table with the same values."""
    for row in [row for _, row in MODEL_ROWS] + [GRAVITY]:
        spec = SPECS[row.name]
        assert (spec.default, spec.minimum, spec.maximum) == (row.default, row.minimum,
                                                              row.maximum)
        assert row.unit in spec.description and row.description in spec.description
    assert SPECS['alpha'].maximum == SPECS['theta'].maximum == math.pi
    assert SPECS['k1'].maximum == 1.0e4 and SPECS['gravity'].maximum == 1000.0


def test_the_table_order_is_the_default_model_first_and_the_other_models_last():
    """model, three_frequency's rows, the node's rows, then coning's and precession's rows."""
    names = [spec.name for spec in PARAMETERS]
    assert names[:6] == ['model', 'k1', 'k2', 'k3', 'eta', 'xi']
    assert names[-5:] == ['alpha', 'omega', 'omega_p', 'omega_s', 'theta']
    assert names.index('gravity') == names.index('start_time_ns') + 1
    assert SPECS['model'].default == 'three_frequency'
    assert SPECS['alpha'].description == 'coning: cone half-angle, rad.'
    assert SPECS['gravity'].description == ('Gravity for the specific force at the pivot, '
                                            'm/s^2; 0 publishes zero linear acceleration.')


@pytest.mark.parametrize('model, row', MODEL_ROWS, ids=[row.name for _, row in MODEL_ROWS])
def test_make_model_and_the_node_refuse_the_same_values(model, row):
    """The bounds are accepted, the next floats outside refused, by the core and the node."""
    for bound, outside in ((row.minimum, -math.inf), (row.maximum, math.inf)):
        values = dict(defaults_of(model), **{row.name: bound})
        if row.name in ('eta', 'xi'):  # eta^2 + xi^2 = 1: the other one is 0 at a bound
            values['xi' if row.name == 'eta' else 'eta'] = 0.0
        assert make_model(model.name, values).parameters()[row.name] == bound
        assert resolve(dict(values, model=model.name)).model_parameters[row.name] == bound
        values[row.name] = float(numpy.nextafter(bound, outside))
        with pytest.raises(ParameterError) as error:
            make_model(model.name, values)
        assert error.value.name == row.name
        with pytest.raises(ParameterError) as error:
            resolve(dict(values, model=model.name))
        assert error.value.name == row.name


def test_gravity_has_one_range_in_the_node_and_the_core():
    """compute_block and resolve accept g up to GRAVITY.maximum and refuse the next float."""
    model = make_model('three_frequency', defaults_of(MODELS['three_frequency']))
    outside = float(numpy.nextafter(GRAVITY.maximum, math.inf))
    block = compute_block(model, Timebase(10_000_000), 1, 1, GRAVITY.maximum)
    assert block.specific_force is not None
    assert resolve({'gravity': GRAVITY.maximum}).gravity == GRAVITY.maximum
    for check in (lambda: compute_block(model, Timebase(10_000_000), 1, 1, outside),
                  lambda: resolve({'gravity': outside}), lambda: GRAVITY.check(-1e-300)):
        with pytest.raises(ParameterError) as error:
            check()
        assert error.value.name == 'gravity'


def test_the_config_carries_the_model_it_validated():
    """The model resolve built is in the config; the description rebuilds an equal one."""
    config = resolve({'model': 'coning', 'alpha': 0.2, 'omega': 3.0, 'k1': 5.0})
    assert type(config.model) is MODELS['coning']
    assert config.model_name == 'coning'
    assert config.model_parameters == {'alpha': 0.2, 'omega': 3.0}
    rebuilt = config.description(123).build_model()
    assert rebuilt == config.model and hash(rebuilt) == hash(config.model)
    assert rebuilt is not config.model
    assert resolve({'model': 'coning', 'alpha': 0.2, 'omega': 3.0}) == config
    assert resolve({'model': 'coning', 'alpha': 0.3, 'omega': 3.0}).model != config.model
    assert make_model('precession', {'omega_p': 0.2, 'omega_s': 3.0, 'theta': 0.0}) != \
        config.model
