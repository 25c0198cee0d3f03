"""Service configuration, read once from the environment (``CDPR_`` prefix)."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr, ValidationError, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

# -- files-storage (issue 15): bootstrap token, storage -----------------------------------------
MIN_BOOTSTRAP_TOKEN_LENGTH = 32


def _long_enough(token: SecretStr | None) -> SecretStr | None:
    if token is not None and len(token.get_secret_value()) < MIN_BOOTSTRAP_TOKEN_LENGTH:
        raise ValueError(
            f"CDPR_BOOTSTRAP_TOKEN must be at least {MIN_BOOTSTRAP_TOKEN_LENGTH} characters (it "
            f"is {len(token.get_secret_value())}): it is an admin password; make one with "
            "`python3 -c 'import secrets; print(\"cdpr_\" + secrets.token_urlsafe(32))'`"
        )
    return token


def settings_problem(error: ValidationError) -> str:
    """A ValidationError of :class:`Settings` as lines an operator reads (never the values)."""
    lines = []
    for entry in error.errors(include_input=False, include_url=False):
        variable = "CDPR_" + "_".join(str(part) for part in entry["loc"]).upper()
        message = str(entry["msg"]).removeprefix("Value error, ")
        lines.append(message if message.startswith(variable) else f"{variable}: {message}")
    return "\n".join(lines)


# -----------------------------------------------------------------------------------------------


class Settings(BaseSettings):
    """All knobs of the service; every field maps to ``CDPR_<FIELD>`` in the environment."""

    # hide_input_in_errors: a bad value (a token, a URL with a password) is never echoed.
    model_config = SettingsConfigDict(
        env_prefix="CDPR_", extra="ignore", frozen=True, hide_input_in_errors=True
    )

    data_dir: Path = Field(default=Path("./var"), description="Where the embedded files live.")
    database_url: str | None = Field(
        default=None, description="SQLAlchemy URL; default SQLite file `<data_dir>/cdpr.sqlite3`."
    )
    queue_url: str | None = Field(
        default=None,
        description="huey storage: `redis://…` for RedisHuey; default SqliteHuey in the data dir.",
    )
    queue_name: str = Field(default="cdpr-sag", description="huey name (Redis key prefix).")
    auth: Literal["on", "off"] = Field(default="on", description="`off`: local experiments only.")
    bootstrap_token: SecretStr | None = Field(
        default=None,
        description="If set, an `admin` token of team `default` (at least 32 "
        "characters); a restart with another one replaces it.",
    )
    auth_cache_seconds: float = Field(
        default=5.0, ge=0, description="How long a process trusts a verified token without the DB."
    )
    max_poses: int = Field(default=200_000, ge=1, description="Poses per request; 413 beyond.")
    max_pose_cables: int = Field(
        default=1_600_000,
        ge=1,
        description="Poses x cables per request (memory bound: 200,000 poses of 8 cables); 413.",
    )
    max_body_bytes: int = Field(
        default=32 * 1024 * 1024, ge=1024, description="Request body limit in bytes; 413 beyond."
    )
    # -- edge-cost (issue 15): bounded compute, slow clients -----------------------------------
    request_deadline_seconds: float = Field(
        default=30.0,
        ge=0,
        description="A request's computation (IK, workspace) is stopped after this long and "
        "answered 504 problem+json, like PostgreSQL's statement_timeout; 0: none.",
    )
    compute_threads: int = Field(
        default=2,
        ge=1,
        description="Threads of the compute pool that runs the solves too "
        "large for the event loop.",
    )
    compute_budget_seconds: float = Field(
        default=120.0,
        gt=0,
        description="Estimated seconds of work the compute pool admits at once (queued or "
        "running); a request beyond is 503 problem+json with Retry-After.",
    )
    inline_compute_seconds: float = Field(
        default=0.005,
        ge=0,
        description="Work estimated under this runs on the event loop (batched); above, in "
        "the compute pool.",
    )
    header_timeout_seconds: float = Field(
        default=10.0,
        gt=0,
        description="A connection that has not sent a whole request head within this long "
        "(from connecting, or after its previous response) is closed.",
    )
    body_timeout_seconds: float = Field(
        default=30.0,
        gt=0,
        description="A request whose body stalls (no bytes) for this long is answered 408 and "
        "its connection closed.",
    )
    max_connections: int = Field(
        default=1000,
        ge=1,
        description="Open connections per API process; one more is closed at once, and "
        "requests beyond it are 503.",
    )
    keep_alive_seconds: int = Field(
        default=5, ge=1, description="An idle keep-alive connection is closed after this long."
    )
    # -- rel-compute (issue 23): the parse of a large body -----------------------------------------
    max_body_values: int = Field(
        default=3_000_000,
        ge=1000,
        description="JSON values (counted by their separators, before parsing) in a request body "
        "over 256 KiB; 413 beyond: bounds the memory of a parse (about 80 bytes per value).",
    )
    # -------------------------------------------------------------------------------------------
    sqlite_busy_timeout_ms: int = Field(default=5000, ge=0)
    job_heartbeat_seconds: float = Field(
        default=2.0, gt=0, description="How often a worker writes a running job's heartbeat."
    )
    job_stale_seconds: float = Field(
        default=30.0,
        gt=0,
        description="A running job whose heartbeat is older than this lost its worker: the "
        "reaper re-enqueues it (or fails it after `job_max_attempts`).",
    )
    job_max_attempts: int = Field(default=3, ge=1, description="Claims per job before `failed`.")
    job_requeue_seconds: float = Field(
        default=60.0,
        gt=0,
        description="A job queued this long without a claim is enqueued again (a lost message).",
    )
    reaper_interval_seconds: float = Field(
        default=5.0, gt=0, description="How often each worker's reaper looks for stale jobs."
    )
    # -- files-storage (issue 15): storage faults -----------------------------------------------
    min_free_bytes: int = Field(
        default=64 * 1024**2,
        ge=0,
        description="Readiness reports `storage: full` when the filesystem of a local file of the "
        "service (SQLite database, SqliteHuey queue, data directory) has less free.",
    )
    storage_fault_seconds: float = Field(
        default=60.0,
        ge=0,
        description="How long readiness reports a storage fault (a write refused for a full "
        "disk, database or Redis) after this process last saw one.",
    )
    job_storage_wait_seconds: float = Field(
        default=600.0,
        ge=0,
        description="A job whose result cannot be stored because the storage is full waits this "
        "long for space (status `running`, progress `waiting_for_storage`), then "
        "fails with the reason.",
    )
    _bootstrap_token_length = field_validator("bootstrap_token")(_long_enough)
    db_pool_size: int = Field(default=5, ge=1)
    max_training_bytes: int = Field(
        default=4 * 1024**3,
        ge=1,
        description="Estimated peak memory of one training job's fit (one block of rows, the "
        "normal equations of rules x cables, and the data: service.models.memory); "
        "a larger `POST /models` is 422. Each job "
        "thread of a worker may use this much at once.",
    )
    # -- rel-storage (issue 23): per-team quota on queued work --------------------------------
    job_team_max_queued: int = Field(
        default=50,
        ge=1,
        description="Jobs one team may have `queued` at once; one more is 429 (Retry-After).",
    )
    job_team_max_queued_seconds: float = Field(
        default=4 * 3600.0,
        gt=0,
        description="Estimated compute seconds of one team's `queued` jobs together; a job that "
        "would go beyond is 429 (a single job larger than this is accepted when the "
        "team has nothing queued).",
    )
    job_fair_claim: bool = Field(
        default=True,
        description="A worker given a job of a team that already runs jobs claims instead the "
        "oldest queued job of the team that runs the fewest, if that is fewer.",
    )

    @cached_property
    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'cdpr.sqlite3').as_posix()}"

    @property
    def queue_sqlite_path(self) -> Path:
        """The SqliteHuey file of the embedded default (used when ``queue_url`` is unset)."""
        return self.data_dir / "queue.sqlite3"

    @property
    def is_sqlite(self) -> bool:
        return self.resolved_database_url.startswith("sqlite")

    @property
    def is_embedded(self) -> bool:
        """True when nothing external is configured: SQLite database and SQLite queue."""
        return self.database_url is None and self.queue_url is None

    @property
    def auth_enabled(self) -> bool:
        return self.auth == "on"
