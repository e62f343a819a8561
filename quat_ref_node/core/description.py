"""The machine-readable description from which any consumer regenerates truth."""

from dataclasses import asdict, dataclass, field
import json
from typing import Any, Dict

from .errors import ParameterError, require_real
from .models import make_model, ReferenceModel
from .timebase import Timebase

FORMAT = 'quat_ref_node/model'
FORMAT_VERSION = 1


@dataclass(frozen=True)
class ModelDescription:
    """
    Everything needed to regenerate every published value at any stamp.

    :param model: the model name (a key of :data:`quat_ref_node.core.models.MODELS`).
    :param parameters: the model's parameters.
    :param dt_ns: the tick length, ns.
    :param t0_ns: the stamp of model time 0 (tick 0), ns.
    :param gravity: g used for the specific force, m/s^2 (0 when not modelled).
    :param frame_id: the body (IMU) frame.
    :param reference_frame_id: the reference (world) frame.
    :param package_version: the version of quat_ref_node that wrote it.
    """

    model: str
    parameters: Dict[str, float]
    dt_ns: int
    t0_ns: int
    gravity: float = 0.0
    frame_id: str = 'imu_link'
    reference_frame_id: str = 'world'
    package_version: str = field(default='')

    def build_model(self) -> ReferenceModel:
        """Return the described model."""
        return make_model(self.model, self.parameters)

    def timebase(self) -> Timebase:
        """Return the described tick timing."""
        return Timebase(self.dt_ns, self.t0_ns)

    def to_json(self) -> str:
        """Return the description as one JSON object (floats round-trip exactly)."""
        return json.dumps({'format': FORMAT, 'format_version': FORMAT_VERSION, **asdict(self)},
                          sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> 'ModelDescription':
        """
        Parse a description written by :meth:`to_json`.

        :param text: the JSON text.
        :raises ParameterError: if it is not a quat_ref_node model description.
        """
        try:
            data: Dict[str, Any] = json.loads(text)
        except (TypeError, ValueError) as error:
            raise ParameterError('model description', text[:80], f'valid JSON ({error})') from None
        if not isinstance(data, dict) or data.get('format') != FORMAT:
            raise ParameterError('model description', text[:80],
                                 f'a JSON object with "format": "{FORMAT}"')
        if data.get('format_version') != FORMAT_VERSION:
            raise ParameterError('format_version', data.get('format_version'),
                                 f'{FORMAT_VERSION} (written by a different quat_ref_node)')
        fields = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        try:
            description = cls(**fields)
            description.build_model()  # validates the model parameters
        except TypeError as error:  # a field missing, parameters not a mapping, ...
            raise ParameterError('model description', text[:80], f'all fields ({error})') from None
        for name in ('frame_id', 'reference_frame_id', 'package_version'):
            if not isinstance(getattr(description, name), str):
                raise ParameterError(name, getattr(description, name), 'a string')
        require_real('gravity', description.gravity, 0.0, 1000.0, 'm/s^2')
        description.timebase()
        return description
