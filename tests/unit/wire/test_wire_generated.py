"""The committed protobuf modules are what the .proto files generate; the contract has
every message the architecture names."""

import pytest

from uavoran.wire import generate, messages

pytest.importorskip("grpc_tools", reason="grpcio-tools (the [dev] extra) generates the code")


def test_committed_modules_match_the_proto_files() -> None:
    rendered = generate.render()
    committed = generate.committed()
    assert sorted(rendered) == sorted(committed), "generated file set differs"
    stale = [name for name in rendered if rendered[name] != committed[name]]
    assert not stale, f"stale generated modules {stale}: run `python -m uavoran.wire.generate`"


def test_check_command_passes_on_the_committed_tree() -> None:
    assert generate.main(["--check"]) == 0


@pytest.mark.parametrize(
    "name",
    [
        "Telemetry",
        "Mission",
        "MissionResult",
        "ModelArtifact",
        "ModelRegistered",
        "TrainingRecord",
        "RadioMap",
        "ActionRequest",
        "ActionReply",
        "UploadAck",
        "Error",
    ],
)
def test_every_message_of_the_contract_is_in_package_uavoran_v1(name: str) -> None:
    assert getattr(messages, name).DESCRIPTOR.full_name == f"uavoran.v1.{name}"


def test_action_request_model_id_is_optional() -> None:
    request = messages.ActionRequest(uav_id="u", scenario="base", observation=[0.5, 1.0])
    assert not request.HasField("model_id")
    request.model_id = "m"
    assert request.HasField("model_id")
