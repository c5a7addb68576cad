"""SQLAlchemy 2 models of the primitive store (DESIGN §5 library).

A *primitive* is a named grasp skill (grasp type, fingers, volar flag, hand model) whose
content lives in immutable, numbered *versions* (the VSG + DMP payload as JSON, with the
SHA-256 of its canonical JSON as strong ETag). *Aliases* (``latest``, ``stable``, …) name a
version and keep their history; *demonstrations* record where a version came from; the
*audit log* is append-only and doubles as the change feed of ``/v1/events``.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

# SQLite only gives AUTOINCREMENT (never reused ids, so the audit id is monotonic) to an
# INTEGER PRIMARY KEY; PostgreSQL gets a 64-bit identity column.
BigId = BigInteger().with_variant(sqlite.INTEGER(), "sqlite")
JsonDoc = JSON().with_variant(postgresql.JSONB(), "postgresql")


class UTCDateTime(TypeDecorator[dt.datetime]):
    """Timezone-aware UTC datetimes on every backend (SQLite stores naive text)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: dt.datetime | None, dialect: Any) -> dt.datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given to a UTC column")
        value = value.astimezone(dt.UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: dt.datetime | None, dialect: Any) -> dt.datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=dt.UTC) if value.tzinfo is None else value.astimezone(dt.UTC)


def utc_now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


class Base(DeclarativeBase):
    pass


class Primitive(Base):
    __tablename__ = "primitive"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(128), unique=True)
    grasp_type: Mapped[str] = mapped_column(String(64), index=True)
    fingers_mask: Mapped[int] = mapped_column(Integer)
    """Bit i set when fingertip i takes part (0 thumb … 4 pinkie)."""
    volar: Mapped[bool] = mapped_column(Boolean)
    hand_model: Mapped[str] = mapped_column(String(128))
    description: Mapped[str] = mapped_column(Text, default="")
    row_version: Mapped[int] = mapped_column(Integer, default=1)
    latest_version: Mapped[int] = mapped_column(Integer, default=0)
    """Highest version number given out; the next version gets latest_version + 1."""
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    updated_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    deleted_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime, nullable=True)

    tags: Mapped[list[PrimitiveTag]] = relationship(
        back_populates="primitive", cascade="all, delete-orphan", order_by="PrimitiveTag.tag"
    )
    aliases: Mapped[list[Alias]] = relationship(back_populates="primitive", order_by="Alias.name")


class PrimitiveTag(Base):
    __tablename__ = "primitive_tag"

    primitive_id: Mapped[int] = mapped_column(ForeignKey("primitive.id", ondelete="CASCADE"), primary_key=True)
    tag: Mapped[str] = mapped_column(String(64), primary_key=True)
    primitive: Mapped[Primitive] = relationship(back_populates="tags")

    __table_args__ = (Index("ix_primitive_tag_tag", "tag"),)


class PrimitiveVersion(Base):
    __tablename__ = "primitive_version"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    primitive_id: Mapped[int] = mapped_column(ForeignKey("primitive.id"))
    number: Mapped[int] = mapped_column(Integer)
    payload: Mapped[dict[str, Any]] = mapped_column(JsonDoc)
    content_sha256: Mapped[str] = mapped_column(String(64))
    parent_number: Mapped[int | None] = mapped_column(Integer, nullable=True)
    producer: Mapped[str] = mapped_column(String(128))
    metrics: Mapped[dict[str, Any]] = mapped_column(JsonDoc)
    status: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    created_by: Mapped[str] = mapped_column(String(128))

    demonstrations: Mapped[list[Demonstration]] = relationship(
        secondary="version_demonstration", order_by="Demonstration.id"
    )

    __table_args__ = (
        UniqueConstraint("primitive_id", "number", name="uq_version_number"),
        UniqueConstraint("primitive_id", "content_sha256", name="uq_version_content"),
    )


class Demonstration(Base):
    __tablename__ = "demonstration"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    source: Mapped[str] = mapped_column(String(64))
    robot: Mapped[str] = mapped_column(String(64))
    object_id: Mapped[str] = mapped_column(String(128))
    modality: Mapped[str] = mapped_column(String(32))
    data: Mapped[Any | None] = mapped_column(JsonDoc, nullable=True)
    """Demonstration data stored inline (JSON), or None when it is referenced by ``data_uri``."""
    data_uri: Mapped[str | None] = mapped_column(String(2048), nullable=True)
    content_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    created_by: Mapped[str] = mapped_column(String(128))


class VersionDemonstration(Base):
    __tablename__ = "version_demonstration"

    version_id: Mapped[int] = mapped_column(ForeignKey("primitive_version.id", ondelete="CASCADE"), primary_key=True)
    demonstration_id: Mapped[int] = mapped_column(ForeignKey("demonstration.id"), primary_key=True)

    __table_args__ = (Index("ix_version_demonstration_demo", "demonstration_id"),)


class Alias(Base):
    __tablename__ = "alias"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    primitive_id: Mapped[int] = mapped_column(ForeignKey("primitive.id"))
    name: Mapped[str] = mapped_column(String(64))
    version_number: Mapped[int] = mapped_column(Integer)
    row_version: Mapped[int] = mapped_column(Integer, default=1)
    updated_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    primitive: Mapped[Primitive] = relationship(back_populates="aliases")

    __table_args__ = (UniqueConstraint("primitive_id", "name", name="uq_alias_name"),)


class AliasChange(Base):
    __tablename__ = "alias_change"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    alias_id: Mapped[int] = mapped_column(ForeignKey("alias.id"), index=True)
    previous_number: Mapped[int | None] = mapped_column(Integer, nullable=True)
    version_number: Mapped[int] = mapped_column(Integer)
    actor: Mapped[str] = mapped_column(String(128))
    changed_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)


class AuditEntry(Base):
    """Append-only log of every committed change; its id orders the change feed."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    actor: Mapped[str] = mapped_column(String(128))
    action: Mapped[str] = mapped_column(String(32))
    target: Mapped[str] = mapped_column(String(256))
    primitive: Mapped[str | None] = mapped_column(String(128), nullable=True)
    version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    before_sha256: Mapped[str | None] = mapped_column(String(64), nullable=True)
    after_sha256: Mapped[str | None] = mapped_column(String(64), nullable=True)

    __table_args__ = ({"sqlite_autoincrement": True},)


class IdempotencyKey(Base):
    __tablename__ = "idempotency_key"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    token_id: Mapped[int] = mapped_column(ForeignKey("api_token.id"))
    key: Mapped[str] = mapped_column(String(255))
    operation: Mapped[str] = mapped_column(String(300))
    request_sha256: Mapped[str] = mapped_column(String(64))
    state: Mapped[str] = mapped_column(String(16))
    """``in_flight`` while the first request runs, ``done`` once its response is stored."""
    response_status: Mapped[int | None] = mapped_column(Integer, nullable=True)
    response_body: Mapped[Any | None] = mapped_column(JsonDoc, nullable=True)
    response_headers: Mapped[dict[str, str] | None] = mapped_column(JsonDoc, nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)

    __table_args__ = (UniqueConstraint("token_id", "key", name="uq_idempotency_key"),)


class ApiToken(Base):
    """A bearer token: the public prefix finds the row, the SHA-256 of the secret proves it."""

    __tablename__ = "api_token"

    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(128), unique=True)
    prefix: Mapped[str] = mapped_column(String(32), unique=True)
    secret_sha256: Mapped[str] = mapped_column(String(64))
    scopes: Mapped[str] = mapped_column(String(64))
    """Space separated, from ``read write admin``."""
    created_at: Mapped[dt.datetime] = mapped_column(UTCDateTime, default=utc_now)
    expires_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime, nullable=True)
    revoked_at: Mapped[dt.datetime | None] = mapped_column(UTCDateTime, nullable=True)
