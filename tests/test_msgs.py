"""Messages: schemas match the types, and validation at the boundary rejects what it must."""

from __future__ import annotations

import json

import jsonschema
import msgspec
import pytest

from mobman import SCHEMAS_DIR, msgs
from mobman.errors import MessageError
from mobman.msgs.schema import drift, json_schema


def sample_joint_state(**changes):
    fields = dict(
        robot="wam",
        tick=1,
        stamp_ns=1000,
        names=("a", "b"),
        position=(0.0, 1.0),
        velocity=(0.0, 0.0),
        effort=(0.5, -0.5),
    )
    fields.update(changes)
    return fields


def test_checked_in_schemas_match_the_types():
    """Every message type has a checked-in schema equal to the one generated now, and no schema is orphaned."""
    assert drift(SCHEMAS_DIR) == []


def test_every_type_is_registered_under_its_schema_name():
    """The registry maps 'mobman.<Type>' to the type and every exported type is registered."""
    types = msgs.message_types()
    assert types["mobman.JointState"] is msgs.JointState
    for name, t in types.items():
        assert name == "mobman." + t.__name__


EXAMPLES = [
    msgs.JointState(**sample_joint_state()),
    msgs.JointEffortCommand(controller="c", tick=4, names=("a",), effort=(1.5,)),
    msgs.Clock(tick=3, stamp_ns=3_000_000),
    msgs.BasePose(
        robot="twil", frame="world", tick=1, stamp_ns=1, x_m=1.0, y_m=-2.0, theta_rad=0.3
    ),
    msgs.BaseGoal(x_m=-0.5, y_m=-1.2, theta_rad=-2.0),
    msgs.BaseAcceleration(v_dot_m_s2=0.075, omega_dot_rad_s2=0.0),
    msgs.JointTarget(position=(0.05,) * 7),
    msgs.ControllerStatus(controller="c", tick=1, stamp_ns=1, names=("e",), values=(0.1,)),
    msgs.ControllerState(
        name="c",
        type="computed_torque",
        host="wam_ctrl",
        state="active",
        claimed_interfaces=("wam_joint_1/effort",),
    ),
    msgs.SwitchRequest(activate=("a",), deactivate=("b",), strictness="BEST_EFFORT", timeout_s=1.0),
    msgs.SwitchReply(
        ok=False, message="m", dropped=(msgs.DroppedController(name="x", reason="r"),)
    ),
    msgs.SetParametersRequest(name="c", parameters={"k5": 0.1, "joints": ("a", "b"), "on": True}),
    msgs.ParameterEstimate(
        robot="twil", tick=1, stamp_ns=1, names=("K5",), values=(0.1,), covariance=(0.01,)
    ),
    msgs.ActivityEvent(
        seq=1, source="sim", kind="watchdog", message="tripped", details={"owner": "c"}
    ),
    msgs.Error(code="conflict", message="wam_joint_1/effort is held by x"),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_encoded_messages_validate_against_their_checked_in_schema(message):
    """The JSON of a message validates against schemas/<name>.json and decodes back to an equal message."""
    schema = json.loads((SCHEMAS_DIR / f"{message.schema_name}.json").read_text())
    payload = msgs.encode(message)
    jsonschema.Draft202012Validator(schema).validate(json.loads(payload))
    assert msgs.decode(payload, type(message), schema=message.schema_name) == message


def test_schema_rejects_what_the_decoder_rejects_structurally():
    """The checked-in JointState schema rejects an unknown field and a missing field, like the decoder."""
    schema = json_schema(msgs.JointState)
    validator = jsonschema.Draft202012Validator(schema)
    good = json.loads(msgs.encode(msgs.JointState(**sample_joint_state())))
    assert validator.is_valid(good)
    assert not validator.is_valid({**good, "extra": 1})
    assert not validator.is_valid({k: v for k, v in good.items() if k != "tick"})


def test_messages_are_immutable():
    """Assigning to a message field raises."""
    m = msgs.JointState(**sample_joint_state())
    with pytest.raises(AttributeError):
        m.tick = 5  # type: ignore[misc]


@pytest.mark.parametrize(
    "changes",
    [
        {"position": (0.0,)},
        {"effort": (0.0, 1.0, 2.0)},
        {"velocity": (float("nan"), 0.0)},
        {"effort": (float("inf"), 0.0)},
        {"names": ("a", "a")},
    ],
    ids=["short", "long", "nan", "inf", "duplicate-names"],
)
def test_constructing_an_invalid_joint_state_fails(changes):
    """Mismatched arrays, NaN/inf and duplicate names are refused at construction."""
    with pytest.raises((ValueError, msgspec.ValidationError)):
        msgs.JointState(**sample_joint_state(**changes))


@pytest.mark.parametrize(
    "payload",
    [
        b"not json",
        b'{"robot":"wam"}',
        b'{"robot":"wam","tick":1,"stamp_ns":1,"names":["a"],"position":[1e400],"velocity":[0],"effort":[0]}',
        b'{"robot":"wam","tick":1,"stamp_ns":1,"names":["a"],"position":[NaN],"velocity":[0],"effort":[0]}',
        b'{"robot":"wam","tick":1,"stamp_ns":1,"names":["a","b"],"position":[1],"velocity":[0],"effort":[0]}',
        b'{"robot":"wam","tick":"1","stamp_ns":1,"names":["a"],"position":[1],"velocity":[0],"effort":[0]}',
        b'{"robot":"wam","tick":1,"stamp_ns":1,"names":["a"],"position":[1],"velocity":[0],"effort":[0],"x":1}',
    ],
    ids=["not-json", "missing", "overflow", "nan", "mismatch", "wrong-type", "unknown-field"],
)
def test_decoding_malformed_payloads_raises_message_error(payload):
    """Every class of malformed payload becomes a MessageError naming the type."""
    with pytest.raises(MessageError) as info:
        msgs.decode(payload, msgs.JointState, key_expr="mobman/wam/joint_states")
    assert info.value.type_name == "JointState"


def test_absurd_array_length_is_rejected():
    """An array longer than MAX_ARRAY_LEN is rejected even when consistent."""
    n = msgs.base.MAX_ARRAY_LEN + 1
    payload = json.dumps(
        {
            "robot": "w",
            "tick": 1,
            "stamp_ns": 1,
            "names": [f"j{i}" for i in range(n)],
            "position": [0] * n,
            "velocity": [0] * n,
            "effort": [0] * n,
        }
    ).encode()
    with pytest.raises(MessageError):
        msgs.decode(payload, msgs.JointState)


def test_wrong_schema_name_is_rejected():
    """A valid JointState payload carried with another schema name is refused."""
    payload = msgs.encode(msgs.JointState(**sample_joint_state()))
    with pytest.raises(MessageError):
        msgs.decode(payload, msgs.JointState, schema="mobman.Clock")
    with pytest.raises(MessageError):
        msgs.decode_any(payload, "mobman.DoesNotExist")
