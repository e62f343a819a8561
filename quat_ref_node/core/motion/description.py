"""The machine-readable description from which any consumer regenerates truth."""

from dataclasses import asdict, dataclass, field, fields, MISSING
import json
from typing import Any, Dict, Optional

from .models import GRAVITY, make_model, model_parameter_names, ReferenceModel
from .navigation import NavigationMotion
from .vibration import vibrated
from ..algebra.timebase import Timebase
from ..bounded_json import parse_description, QUOTED_PREFIX
from ..errors import DescriptionError, ParameterError, require_text

FORMAT = 'quat_ref_node/model'
FORMAT_VERSION = 1
#: Longest description accepted, UTF-8 bytes. A real one is under 1 kB; longer text is refused
#: before parsing, so no consumer parses, keeps or re-publishes a huge string.
MAX_DESCRIPTION_BYTES = 64 * 1024
#: Deepest nesting of JSON arrays and objects accepted: the description, its navigation
#: object, the translation, its parameters, the harmonics preset's list of terms, a term and its
#: amplitude vector. json.loads recurses once per level, so deeper text is refused before it.
MAX_DESCRIPTION_DEPTH = 7
#: Longest model, frame or version name accepted, characters (the frame is in every message).
MAX_NAME_LENGTH = 256
#: Fields left out of the JSON when they are None.
OPTIONAL_FIELDS = ('navigation', 'body_frame_id', 'timing', 'faults', 'front_end',
                   'vibration')


@dataclass(frozen=True)
class ModelDescription:
    """
    Everything needed to regenerate every published value at any stamp.

    :param model: the model name (a key of :data:`quat_ref_node.core.motion.models.MODELS`).
    :param parameters: the model's parameters.
    :param dt_ns: the tick length, ns.
    :param t0_ns: the stamp of model time 0 (tick 0), ns.
    :param gravity: g used for the specific force, m/s^2 (0 when not modelled).
    :param frame_id: the body (IMU) frame.
    :param reference_frame_id: the reference (world) frame.
    :param package_version: the version of quat_ref_node that wrote it.
    :param navigation: the navigation-grade motion around the model (docs/model.md §15): the
        data of :meth:`NavigationMotion.description` but ``rotation`` and ``gravity``, which
        are the fields above; None (absent from the JSON, as in every description before it
        existed): the body pivots in place.
    :param body_frame_id: the body frame, with ``navigation`` (else None and absent).
    :param timing: the sensor's timing (docs/timing.md): the values of
        :meth:`~quat_ref_node.core.imu.sensor_timing.SensorTiming.values`, every field that is not
        its default and the seed; None (absent, as before it existed): the ideal timing.
    :param faults: the sensor's faults (docs/timing.md §9): the data of
        :meth:`~quat_ref_node.core.imu.faults.Faults.description`; None (absent): none.
    :param front_end: the sensors' band-limited front ends (docs/front_end.md): the data of
        :meth:`~quat_ref_node.core.imu.front_end_output.FrontEnds.description`; None (absent):
        none.
    :param vibration: the angular vibration of the body (docs/vibration.md): the data of
        :meth:`~quat_ref_node.core.motion.vibration.AngularVibration.description`; None
        (absent): none.
    """

    model: str
    parameters: Dict[str, float]
    dt_ns: int
    t0_ns: int
    gravity: float = 0.0
    frame_id: str = 'imu_link'
    reference_frame_id: str = 'world'
    package_version: str = field(default='')
    navigation: Optional[Dict[str, Any]] = None
    body_frame_id: Optional[str] = None
    timing: Optional[Dict[str, Any]] = None
    faults: Optional[Dict[str, Any]] = None
    front_end: Optional[Dict[str, Any]] = None
    vibration: Optional[Dict[str, Any]] = None

    def build_model(self) -> ReferenceModel:
        """Return the described model."""
        return vibrated(make_model(self.model, self.parameters), self.vibration)

    def build_motion(self) -> NavigationMotion:
        """Return the described motion (without navigation: the model pivoting in place)."""
        return NavigationMotion.from_description({
            'rotation': {'model': self.model, 'parameters': self.parameters,
                         **({} if self.vibration is None else {'vibration': self.vibration})},
            'gravity': self.gravity, **(self.navigation or {})})

    def timebase(self) -> Timebase:
        """Return the described tick timing."""
        return Timebase(self.dt_ns, self.t0_ns)

    def to_json(self) -> str:
        """Return the description as one JSON object (floats round-trip exactly)."""
        data = asdict(self)
        for name in OPTIONAL_FIELDS:  # absent when off: the JSON of a pivot stays as it was
            if data[name] is None:
                del data[name]
        return json.dumps({'format': FORMAT, 'format_version': FORMAT_VERSION, **data},
                          sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> 'ModelDescription':
        """
        Parse a description written by :meth:`to_json`; refuse anything else, whatever it is.

        The text may come from any node on the ROS domain or from any bag: it is bounded in
        size (:data:`MAX_DESCRIPTION_BYTES`) and nesting (:data:`MAX_DESCRIPTION_DEPTH`) before
        it is parsed, and every field is checked for type and range.

        :param text: the JSON text.
        :raises DescriptionError: if it is not a valid quat_ref_node model description.
        """
        try:
            return cls._checked(text)
        except DescriptionError:
            raise
        except ParameterError as error:  # a field out of its range: the description is bad
            raise DescriptionError(error.name, error.value, error.allowed) from None

    @classmethod
    def _checked(cls, text: str) -> 'ModelDescription':
        data = parse_description(text, 'model description', FORMAT, FORMAT_VERSION,
                                 MAX_DESCRIPTION_BYTES, MAX_DESCRIPTION_DEPTH)
        missing = [f.name for f in fields(cls) if f.default is MISSING and f.name not in data]
        if missing:
            raise DescriptionError('model description', text[:QUOTED_PREFIX],
                                   'all fields (missing: ' + ', '.join(missing) + ')')
        model = require_text('model', data['model'], MAX_NAME_LENGTH)
        parameters = data['parameters']
        if not isinstance(parameters, dict):
            raise DescriptionError('parameters', parameters, 'a JSON object of numbers')
        allowed = model_parameter_names(model)  # refuses an unknown model
        for name, value in parameters.items():
            if name not in allowed:
                raise DescriptionError('parameters', name, f'a parameter of {model}: '
                                       + ', '.join(allowed))
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DescriptionError(name, value, 'a number')
        text_fields = {name: require_text(name, data[name], MAX_NAME_LENGTH)
                       for name in ('frame_id', 'reference_frame_id', 'package_version',
                                    'body_frame_id') if name in data}
        navigation = data.get('navigation')
        if navigation is not None and (not isinstance(navigation, dict)
                                       or {'rotation', 'gravity'} & set(navigation)):
            raise DescriptionError('navigation', navigation, 'a JSON object of the navigation '
                                   'settings (without rotation and gravity, which are the '
                                   "description's model and gravity)")
        timing = data.get('timing')
        if timing is not None and (not isinstance(timing, dict) or not all(
                isinstance(value, (bool, int, float, str)) for value in timing.values())):
            # its fields' ranges are the timing's own, checked where it is built
            # (ImuStream.from_descriptions)
            raise DescriptionError('timing', timing, 'a JSON object of the timing values')
        faults = data.get('faults')
        if faults is not None and not isinstance(faults, dict):
            raise DescriptionError('faults', faults, 'a JSON object of the faults')
        front_end = data.get('front_end')
        if front_end is not None and not isinstance(front_end, dict):
            # its fields are the front end's, checked where it is built (from_descriptions)
            raise DescriptionError('front_end', front_end, 'a JSON object of the front ends')
        vibration = data.get('vibration')
        if vibration is not None and not isinstance(vibration, dict):
            raise DescriptionError('vibration', vibration, 'a JSON object of the vibration')
        description = cls(model=model, parameters=parameters, dt_ns=data['dt_ns'],
                          t0_ns=data['t0_ns'], gravity=data.get('gravity', 0.0),
                          navigation=navigation, timing=timing, faults=faults,
                          front_end=front_end, vibration=vibration, **text_fields)
        try:
            description.build_model()  # the model's own ranges, e.g. eta^2 + xi^2 = 1
        except TypeError:  # the types are checked above: a parameter is missing
            raise DescriptionError('parameters', parameters, f'the required parameters of '
                                   f'{model} (it takes ' + ', '.join(allowed) + ')') from None
        GRAVITY.check(description.gravity)
        if navigation is not None:
            try:
                description.build_motion()  # every navigation entry, type and range
            except TypeError:  # a preset's parameters that are not its own
                raise DescriptionError('navigation', navigation, 'the settings '
                                       'NavigationMotion.description writes') from None
        description.timebase()  # dt_ns and t0_ns: integers in range
        return description
