"""Schemas of every message the app accepts (pydantic): types, ranges, no unknown fields.

Websocket (``/ws/teleop``) client → server messages are a tagged union on ``type``; HTTP bodies have
one model per endpoint. Size limits come first (before JSON parsing), so an oversized message costs no
parsing and gets an error instead of a crash.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, model_validator

MAX_WS_MESSAGE = 4096  # bytes: the largest legitimate teleop message is ~100 bytes
MAX_HTTP_BODY = 64 * 1024  # bytes: answers and labels
MAX_TRACE_BODY = 4 * 1024 * 1024  # bytes: an uploaded trace JSON (a 1000-activation run is ~1 MB)
Direction = Literal["up", "down", "left", "right", "raise", "lower"]  # raise/lower: the gear task's z


class ProtocolError(ValueError):
    """A message that is too large, not JSON, or does not match its schema; the text says what is wrong.

    ``status`` is the HTTP status an endpoint answers with: 413 too large, 400 malformed, 422 schema.
    """

    def __init__(self, message: str, status: int = 422):
        super().__init__(message)
        self.status = status


class Strict(BaseModel):
    """No unknown fields, no coercion ("yes" is not a bool, 1.5 is not an int)."""

    model_config = ConfigDict(extra="forbid", strict=True)


# --- teleop websocket -------------------------------------------------------------------------------
class StartMsg(Strict):
    type: Literal["start"]
    task: str = Field(min_length=1, max_length=64)
    lfii: bool = True
    seed: int | None = Field(default=None, ge=0, lt=2**31)


class KeysMsg(Strict):
    type: Literal["keys"]
    seq: int = Field(ge=0, lt=2**53)
    held: list[Direction] = Field(max_length=6)


class GripperMsg(Strict):
    type: Literal["gripper"]
    closed: bool
    seq: int | None = Field(default=None, ge=0, lt=2**53)


class LfiiMsg(Strict):
    type: Literal["lfii"]
    on: bool


class FinishMsg(Strict):
    type: Literal["finish"]


class ResetMsg(Strict):
    type: Literal["reset"]
    seed: int | None = Field(default=None, ge=0, lt=2**31)


class PingMsg(Strict):
    type: Literal["ping"]
    t: float = Field(allow_inf_nan=False)


TeleopMessage = Annotated[StartMsg | KeysMsg | GripperMsg | LfiiMsg | FinishMsg | ResetMsg | PingMsg,
                          Field(discriminator="type")]
TELEOP_ADAPTER: TypeAdapter[Any] = TypeAdapter(TeleopMessage)


# --- HTTP bodies ------------------------------------------------------------------------------------
class QAAnswer(Strict):
    node: int = Field(ge=0, lt=100_000)
    salient: bool


class LabelAnswer(Strict):
    query_id: int = Field(ge=0, lt=2**31)
    valid: bool


class LabelDraw(Strict):
    """A path the person drew: its Bézier control point, clicked on the table (table units)."""

    z: list[float] = Field(min_length=2, max_length=2)

    @model_validator(mode="after")
    def _on_table(self) -> LabelDraw:
        if not all(0.0 <= v <= 1.0 for v in self.z):
            raise ValueError(f"z must lie on the table, [0, 1]², got {list(self.z)}")
        return self


class LabelSettings(Strict):
    user_type: str | None = Field(default=None, min_length=1, max_length=64)
    scene: int | None = Field(default=None, ge=0, lt=100_000)


class OutcomeModel(Strict):
    status: str = Field(max_length=64)
    steps: int = Field(ge=0)
    state_after: list[float] = Field(max_length=4096)
    reward: float = 0.0
    message: str = Field(default="", max_length=4096)
    score_after: float | None = None


class DecisionModel(Strict):
    index: int = Field(ge=0)
    state: list[float] = Field(max_length=4096)
    applicable: dict[str, bool]
    scores: dict[str, float | None]
    predicted: dict[str, list[float]]
    predicted_std: dict[str, list[float]]
    chosen: str | None
    errors: dict[str, str] = Field(default_factory=dict)
    outcome: OutcomeModel | None = None
    greedy_scores: dict[str, float | None] = Field(default_factory=dict)
    predicted_failure: dict[str, float] = Field(default_factory=dict)
    decide_ms: float = Field(default=0.0, ge=0.0)


class TraceModel(BaseModel):
    """A composer trace as :meth:`Trace.to_json` writes it (derived fields such as ``sequence`` allowed)."""

    model_config = ConfigDict(extra="ignore")
    skills: list[str] = Field(min_length=1, max_length=256)
    decisions: list[DecisionModel] = Field(max_length=100_000)
    success: bool
    stop_reason: str = Field(default="", max_length=4096)
    faults: list[dict[str, Any]] = Field(default_factory=list, max_length=100_000)
    seed: int | None = None

    @model_validator(mode="after")
    def _known_skills(self) -> TraceModel:
        known = set(self.skills)
        for d in self.decisions:
            names = (set(d.applicable) | set(d.scores) | set(d.predicted) | set(d.errors) | set(d.greedy_scores)
                     | set(d.predicted_failure))
            bad = names - known
            if d.chosen is not None and d.chosen not in known:
                bad.add(d.chosen)
            if bad:
                raise ValueError(f"decision {d.index} names unknown skill(s) {sorted(bad)}; the trace's skills "
                                 f"are {', '.join(self.skills)}")
        return self


def _explain(err: ValidationError) -> str:
    parts = []
    for e in err.errors()[:5]:
        loc = ".".join(str(p) for p in e["loc"])
        parts.append(f"{loc}: {e['msg']}" if loc else e["msg"])
    return "; ".join(parts)


def _no_constants(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def parse(raw: str | bytes, adapter: TypeAdapter[Any] | type[BaseModel], limit: int) -> Any:
    """Size check, JSON decode and schema validation of one message; raises :class:`ProtocolError`."""
    if len(raw) > limit:
        raise ProtocolError(f"message of {len(raw)} bytes exceeds the {limit}-byte limit", 413)
    try:
        data = json.loads(raw, parse_constant=_no_constants)
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as e:
        raise ProtocolError(f"malformed JSON: {e}", 400) from e
    try:
        if isinstance(adapter, TypeAdapter):
            return adapter.validate_python(data)
        return adapter.model_validate(data)
    except ValidationError as e:
        raise ProtocolError(f"invalid message: {_explain(e)}") from e
