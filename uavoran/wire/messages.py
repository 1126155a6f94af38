"""All the protobuf messages of the wire contract (package ``uavoran.v1``) in one namespace.

``from uavoran.wire.messages import Telemetry`` instead of reaching into the generated
``*_pb2`` modules, which ``python -m uavoran.wire.generate`` rewrites.
"""

from uavoran.wire.action_pb2 import ActionReply, ActionRequest, UavState
from uavoran.wire.common_pb2 import Area, Error, Point2, UploadAck
from uavoran.wire.mission_pb2 import Mission, MissionCancel, MissionResult, MissionStatus
from uavoran.wire.model_pb2 import ModelArtifact, ModelRegistered
from uavoran.wire.radiomap_pb2 import Float32Grid, FusedMap, MeasuredLayer, RadioMap
from uavoran.wire.scenario_pb2 import Scenario
from uavoran.wire.telemetry_pb2 import Telemetry, TelemetryBatch
from uavoran.wire.training_pb2 import EpisodeCurve, TableIMetrics, TrainingRecord

__all__ = [
    "ActionReply",
    "ActionRequest",
    "Area",
    "EpisodeCurve",
    "Error",
    "Float32Grid",
    "FusedMap",
    "MeasuredLayer",
    "Mission",
    "MissionCancel",
    "MissionResult",
    "MissionStatus",
    "ModelArtifact",
    "ModelRegistered",
    "Point2",
    "RadioMap",
    "Scenario",
    "TableIMetrics",
    "Telemetry",
    "TelemetryBatch",
    "TrainingRecord",
    "UavState",
    "UploadAck",
]
