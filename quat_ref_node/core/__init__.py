"""Pure-numpy core: reference models, exact increments, tick timing. No ROS imports here."""

from .algebra.timebase import NS_PER_S, seconds_to_ns, Timebase
from .errors import ParameterError
from .motion.models import (ConingModel, make_model, MODELS, PrecessionModel, ReferenceModel,
                            ThreeFrequencyModel)
from .motion.ticks import compute_block, iter_blocks, TickBlock

__all__ = ['ConingModel', 'MODELS', 'NS_PER_S', 'ParameterError', 'PrecessionModel',
           'ReferenceModel', 'ThreeFrequencyModel',
           'TickBlock', 'Timebase', 'compute_block', 'iter_blocks', 'make_model',
           'seconds_to_ns']
