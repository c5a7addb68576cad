"""Request and response bodies of the library API (pydantic 2).

Every JSON document a client sends is checked for finiteness (no NaN/Infinity, which the
strict parser in ``routing.py`` already refuses), nesting depth, array length, object size
and string length, so no request can store something that would break a reader.
"""

from __future__ import annotations

import datetime as dt
import math
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    JsonValue,
    StringConstraints,
    model_validator,
)

from grasp.vsg import VSGParameters

MAX_JSON_DEPTH = 32
MAX_ARRAY_LENGTH = 10_000
MAX_OBJECT_KEYS = 1_000
MAX_STRING_LENGTH = 65_536
MAX_TAGS = 32
MAX_PAGE_SIZE = 200
DEFAULT_PAGE_SIZE = 50

GRASP_TYPES = (
    "spherical_power",
    "circular_power",
    "heavy_power_wrap",
    "medium_precision_wrap",
    "adducted_wrap",
    "prismatic_wrap",
    "spherical_precision",
    "circular_disk",
    "thumb_4_finger",
    "thumb_3_finger",
    "tripod",
    "pinch",
)
"""The twelve canonical grasp types of thesis Table 8.2 (HELPERS conventions)."""

NAME_PATTERN = r"^[a-z0-9][a-z0-9_.-]{0,127}$"
ALIAS_PATTERN = r"^[a-z][a-z0-9_.-]{0,63}$"
SHA256_PATTERN = r"^[0-9a-f]{64}$"

Name = Annotated[str, StringConstraints(pattern=NAME_PATTERN)]
AliasName = Annotated[str, StringConstraints(pattern=ALIAS_PATTERN)]
Label = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.:/-]{0,63}$")]
Tag = Annotated[str, StringConstraints(pattern=r"^[a-z0-9][a-z0-9_.:-]{0,63}$")]
Text = Annotated[str, StringConstraints(max_length=4096, pattern=r"^[^\x00]*$")]
GraspType = Literal[GRASP_TYPES]  # type: ignore[valid-type]
Finger = Annotated[int, Field(ge=0, le=4, description="0 thumb, 1 index, 2 middle, 3 ring, 4 pinkie")]
Fingers = Annotated[list[Finger], Field(min_length=1, max_length=5)]
VersionStatus = Literal["candidate", "validated", "rejected"]


def check_json(value: Any, depth: int = 0) -> Any:
    """Raise ValueError unless ``value`` is finite JSON within the size caps above."""
    if depth > MAX_JSON_DEPTH:
        raise ValueError(f"JSON nested deeper than {MAX_JSON_DEPTH} levels")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError("NaN and infinite numbers are not allowed")
    elif isinstance(value, str):
        if len(value) > MAX_STRING_LENGTH:
            raise ValueError(f"string longer than {MAX_STRING_LENGTH} characters")
        if "\x00" in value:
            raise ValueError("strings may not contain NUL characters")
    elif isinstance(value, list):
        if len(value) > MAX_ARRAY_LENGTH:
            raise ValueError(f"array longer than {MAX_ARRAY_LENGTH} elements")
        for item in value:
            check_json(item, depth + 1)
    elif isinstance(value, dict):
        if len(value) > MAX_OBJECT_KEYS:
            raise ValueError(f"object with more than {MAX_OBJECT_KEYS} keys")
        for key, item in value.items():
            check_json(key, depth + 1)
            check_json(item, depth + 1)
    return value


JsonObject = Annotated[dict[str, JsonValue], AfterValidator(check_json)]
OptionalJson = Annotated[JsonValue, AfterValidator(check_json)]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# -- primitives ------------------------------------------------------------------------
class PrimitiveCreate(StrictModel):
    name: Name
    grasp_type: GraspType
    fingers: Fingers
    volar: bool = Field(description="The palm takes part in the grasp (volar contact)")
    hand_model: Label
    description: Text = ""
    tags: Annotated[list[Tag], Field(max_length=MAX_TAGS)] = []


class PrimitivePatch(StrictModel):
    """The metadata a JSON merge patch (RFC 7396) may change; ``null`` resets a field."""

    description: Text | None = None
    tags: Annotated[list[Tag], Field(max_length=MAX_TAGS)] | None = None


class Primitive(BaseModel):
    name: str
    grasp_type: str
    fingers: list[int]
    volar: bool
    hand_model: str
    description: str
    tags: list[str]
    row_version: int
    latest_version: int | None = Field(description="Highest version number, null before the first")
    aliases: dict[str, int] = Field(description="Alias name → version number")
    created_at: dt.datetime
    updated_at: dt.datetime


class PrimitivePage(BaseModel):
    items: list[Primitive]
    next_cursor: str | None = Field(description="Pass as `cursor` for the next page; null at the end")


# -- versions --------------------------------------------------------------------------
class PrimitivePayload(BaseModel):
    """The envelope of a stored primitive (grasp-core's VSG + DMP JSON form).

    ``vsg`` must be a ``grasp.vsg.VSGParameters.to_dict()`` document that agrees with the
    envelope (grasp type, volar flag, fingers involved); ``dmp`` is a JSON object (the hand
    approach, grasp-core's form); further fields are kept as they are.
    """

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)

    grasp_type: GraspType
    fingers: Fingers
    volar: bool
    hand_model: Label
    vsg: JsonObject = Field(description="Virtual Spring Grasp parameters (grasp-core JSON form)")
    dmp: JsonObject = Field(description="Dynamic movement primitive of the hand approach")
    metrics: JsonObject | None = None

    @model_validator(mode="after")
    def _vsg_is_a_parameter_set(self) -> PrimitivePayload:
        try:
            vsg = VSGParameters.from_dict(self.vsg)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"vsg is not a VSG parameter set: {exc}") from None
        involved = [int(f) for f in range(5) if vsg.fingers_involved[f]]
        if (vsg.grasp_type, bool(vsg.volar), involved) != (self.grasp_type, self.volar, sorted(set(self.fingers))):
            raise ValueError("vsg grasp_type, volar and fingers_involved must match the payload's")
        return self


class VersionCreate(StrictModel):
    payload: PrimitivePayload
    producer: Label = Field(description="Who made this version, e.g. `learner`")
    parent: Annotated[int, Field(ge=1)] | None = Field(
        default=None, description="Version this one derives from; default: the current latest"
    )
    status: VersionStatus = "candidate"
    metrics: JsonObject = Field(default_factory=dict, description="Free evaluation metrics (not hashed)")
    demonstrations: Annotated[list[Annotated[int, Field(ge=1)]], Field(max_length=256)] = []


class VersionSummary(BaseModel):
    primitive: str
    number: int
    content_sha256: str
    parent: int | None
    producer: str
    status: str
    metrics: dict[str, Any]
    demonstrations: list[int]
    created_at: dt.datetime
    created_by: str


class Version(VersionSummary):
    payload: dict[str, Any]


class VersionPage(BaseModel):
    items: list[VersionSummary]
    next_cursor: str | None


# -- aliases ---------------------------------------------------------------------------
class AliasPut(StrictModel):
    version: Annotated[int, Field(ge=1)]


class Alias(BaseModel):
    primitive: str
    name: str
    version: int
    row_version: int
    updated_at: dt.datetime


class AliasList(BaseModel):
    items: list[Alias]


class AliasChange(BaseModel):
    previous: int | None
    version: int
    actor: str
    changed_at: dt.datetime


class AliasHistory(BaseModel):
    items: list[AliasChange]


# -- demonstrations --------------------------------------------------------------------
class DemonstrationCreate(StrictModel):
    """Provenance of a primitive: stored inline (``data``) or referenced (``data_uri``)."""

    source: Label = Field(description="e.g. `online`, `c3d`, `qualisys_tsv`, `robot_sim`")
    robot: Label = "armar3b"
    object_id: Label
    modality: Literal["markerless_stereo", "mocap", "simulation"]
    data: OptionalJson = None
    data_uri: Annotated[str, StringConstraints(max_length=2048, pattern=r"^[a-z][a-z0-9+.-]*:[^\x00\s]+$")] | None = (
        None
    )
    content_sha256: Annotated[str, StringConstraints(pattern=SHA256_PATTERN)] | None = Field(
        default=None, description="Required with data_uri; computed (and checked if given) for inline data"
    )


class Demonstration(BaseModel):
    id: int
    source: str
    robot: str
    object_id: str
    modality: str
    data: Any = None
    data_uri: str | None
    content_sha256: str
    created_at: dt.datetime
    created_by: str


class DemonstrationSummary(BaseModel):
    id: int
    source: str
    robot: str
    object_id: str
    modality: str
    data_uri: str | None
    content_sha256: str
    created_at: dt.datetime


class DemonstrationPage(BaseModel):
    items: list[DemonstrationSummary]
    next_cursor: str | None


# -- change feed -----------------------------------------------------------------------
class AuditEvent(BaseModel):
    id: int = Field(description="Monotonic audit id; pass the last one seen as `after`")
    at: dt.datetime
    actor: str
    action: str
    target: str
    primitive: str | None
    version: int | None
    before_sha256: str | None
    after_sha256: str | None


class EventPage(BaseModel):
    items: list[AuditEvent]
    last_id: int = Field(description="Id of the last item, or `after` when there are none")


class Health(BaseModel):
    status: Literal["ok"]


class Readiness(BaseModel):
    status: Literal["ready"]
    database: str
    migration: str | None
