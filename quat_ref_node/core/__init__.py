"""Pure-numpy core: reference models, exact increments, tick timing. No ROS imports here."""

from .errors import ParameterError
from .models import (ConingModel, make_model, MODELS, PrecessionModel, ReferenceModel,
                     ThreeFrequencyModel)
from .ticks import compute_block, iter_blocks, TickBlock
from .timebase import NS_PER_S, seconds_to_ns, Timebase

__all__ = ['ConingModel', 'MODELS', 'NS_PER_S', 'ParameterError', 'PrecessionModel',
           'ReferenceModel', 'ThreeFrequencyModel',
           'TickBlock', 'Timebase', 'compute_block', 'iter_blocks', 'make_model',
           'seconds_to_ns']
