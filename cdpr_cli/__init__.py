"""The ``cdpr-sag`` command: serve, worker, migrate, keys (here); ik (``solve.py``) and fk
(``forward.py``), in this process; dataset, train, jobs (``client.py``), robots
(``robots.py``) and trajectories (``trajectories.py``), over a running service's HTTP API."""

from __future__ import annotations

import logging
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Literal, cast

import typer

from service.kit.settings import Settings

if TYPE_CHECKING:
    from service.db.engine import Database

# Plain help (rich_markup_mode=None): the rich one shows a metavar on flags (`--json <bool>`).
app = typer.Typer(
    help="CDPR-Sag: cable robots with sagging cables, as a service.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,
)
keys_app = typer.Typer(
    help="API keys (tokens are shown once, stored hashed).",
    no_args_is_help=True,
    rich_markup_mode=None,
)
app.add_typer(keys_app, name="keys")


@app.callback()
def _check_settings() -> None:
    # A bad setting (e.g. a short CDPR_BOOTSTRAP_TOKEN) stops every command before it starts,
    # in one clear message: no traceback (typer's would show local values), no value echoed.
    from pydantic import ValidationError

    from service.kit.settings import settings_problem

    try:
        Settings()
    except ValidationError as error:
        typer.echo(f"cdpr-sag: bad configuration:\n{settings_problem(error)}", err=True)
        raise typer.Exit(2) from None


def _database(settings: Settings) -> Database:
    from service.db.engine import Database

    return Database.from_settings(settings)


def _existing_database(settings: Settings) -> Database:
    """The database of a command that only reads or changes what is there (`keys list`,
    `keys revoke`): with the embedded SQLite file missing, a clear message and exit 1, instead
    of creating an empty `./var/cdpr.sqlite3` wherever the command was run."""
    if settings.database_url is None:
        path = (settings.data_dir / "cdpr.sqlite3").resolve()
        if not path.is_file():
            typer.echo(
                f"no database at {path}: run this where `cdpr-sag serve` runs (its data "
                "directory is ./var there), or set CDPR_DATA_DIR or CDPR_DATABASE_URL",
                err=True,
            )
            raise typer.Exit(1)
    return _database(settings)


@app.command()
def migrate() -> None:
    """Bring the database schema to the latest migration."""
    from service.db import migrate as migrations

    settings = Settings()
    db = _database(settings)
    try:
        migrations.upgrade(db.engine)
    finally:
        db.dispose()
    typer.echo(f"database at head: {_redact(settings.resolved_database_url)}")


class _WorkerProcess:
    """The background worker beside the API: restarted if it dies, stopped with the API, and
    dying with it if this process is killed (``kill -9``): on Linux the kernel sends it SIGTERM
    when its parent dies (``PR_SET_PDEATHSIG``); elsewhere it polls its parent's pid
    (``--parent-pid``) and stops once it has gone."""

    def __init__(self, threads: int) -> None:
        self.command = [
            sys.executable,
            "-m",
            "cdpr_cli",
            "worker",
            "--threads",
            str(threads),
            "--parent-pid",
            str(os.getpid()),
        ]
        self.process: subprocess.Popen[bytes] | None = None
        self._stopping = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="worker-watchdog", daemon=True)

    def _spawn(self) -> subprocess.Popen[bytes]:
        return subprocess.Popen(self.command, preexec_fn=_die_with_parent(os.getpid()))

    def start(self) -> None:
        self.process = self._spawn()
        self._watchdog.start()

    def _watch(self) -> None:
        while not self._stopping.wait(1.0):
            process = self.process
            if process is not None and process.poll() is not None and not self._stopping.is_set():
                typer.echo(f"worker exited with {process.returncode}; restarting", err=True)
                self.process = self._spawn()

    def stop(self, timeout: float = 15.0) -> None:
        self._stopping.set()
        process = self.process
        if process is None or process.poll() is not None:
            return
        process.send_signal(signal.SIGINT)  # huey: graceful (finish running tasks)
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.terminate()
            try:
                process.wait(5.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _die_with_parent(parent: int) -> Callable[[], None] | None:
    """A ``preexec_fn`` that has the kernel send the child SIGTERM when its parent dies
    (Linux ``prctl(PR_SET_PDEATHSIG)``; it follows the child through ``exec``), and ends it
    at once if the parent died before; None where there is no prctl."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up here, not in the child
    pr_set_pdeathsig, sigterm = 1, int(signal.SIGTERM)

    def arrange() -> None:
        prctl(pr_set_pdeathsig, sigterm, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before prctl
            os._exit(1)

    return arrange


def _watch_parent(parent: int, interval: float = 1.0) -> None:
    """Stop this worker (SIGTERM to itself, its graceful path) once ``parent`` has gone: the
    fallback of PR_SET_PDEATHSIG (another OS, or a parent thread that exited)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(interval)
        logging.getLogger("cdpr.worker").warning(
            "the serve process %d that started this worker is gone: stopping", parent
        )
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


@app.command()
def serve(
    host: Annotated[str, typer.Option(help="Interface to listen on")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port")] = 8000,
    workers: Annotated[int, typer.Option(min=1, help="API processes")] = 1,
    worker_threads: Annotated[int, typer.Option(min=1, help="Threads of the job worker")] = 2,
    log_level: Annotated[str, typer.Option(help="uvicorn log level")] = "info",
    access_log: Annotated[bool, typer.Option(help="Log every request")] = False,
    worker: Annotated[
        bool,
        typer.Option(
            help="Also run a background worker (--no-worker: workers run elsewhere, "
            "`cdpr-sag worker`)"
        ),
    ] = True,
) -> None:
    """Migrate, then run the API and (unless --no-worker) one background worker until Ctrl-C."""
    _one_blas_thread()
    from service.bootstrap import prepare
    from service.kit import server

    settings = Settings()
    db = _database(settings)
    try:
        prepared = prepare(settings, db)
    finally:
        db.dispose()
    if workers > 1:
        metrics_dir = settings.data_dir / "prometheus"
        shutil.rmtree(metrics_dir, ignore_errors=True)
        metrics_dir.mkdir(parents=True)
        os.environ["PROMETHEUS_MULTIPROC_DIR"] = str(metrics_dir.resolve())
    _banner(
        settings,
        host=host,
        port=port,
        prepared_token=prepared.generated_token,
        paper_robot_id=prepared.paper_robot_id,
    )
    background = _WorkerProcess(worker_threads) if worker else None
    if background is not None:
        background.start()
    # uvicorn re-raises the SIGTERM it handled once it has shut down; with the default handler
    # that would end this process on the spot and orphan the worker. Exit through `finally`.
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        server.run(
            host=host, port=port, processes=workers, log_level=log_level, access_log=access_log
        )
    finally:
        if background is not None:
            background.stop()
        typer.echo("stopped API and worker" if background is not None else "stopped API")
        server.exit_if_threads_remain()


def _exit_on_sigterm(_signum: int, _frame: object) -> None:
    raise SystemExit(0)


def banner_curl(base: str) -> str:
    """A command that works as printed once CDPR_TOKEN is exported (tests run it)."""
    return (
        f"curl -s -H \"Authorization: Bearer $CDPR_TOKEN\" -H 'Content-Type: application/json' "
        f"-d '{{\"poses\": [[0, 0, 1]]}}' {base}/api/v1/robots/paper/ik"
    )


def banner_preset_curl(base: str) -> str:
    """Registers the `paper` preset (a new revision each time): the line printed before
    :func:`banner_curl` where serve did not create the robot (PostgreSQL, Redis)."""
    return (
        f'curl -s -X POST -H "Authorization: Bearer $CDPR_TOKEN" {base}/api/v1/robots/presets/paper'
    )


def _banner(
    settings: Settings,
    *,
    host: str,
    port: int,
    prepared_token: str | None,
    paper_robot_id: str | None,
) -> None:
    shown = "127.0.0.1" if host in ("0.0.0.0", "") else "::1" if host == "::" else host
    base = f"http://[{shown}]:{port}" if ":" in shown else f"http://{shown}:{port}"
    queue = _redact(settings.queue_url) if settings.queue_url else settings.queue_sqlite_path
    lines = [
        f"CDPR-Sag listening on {base}  (OpenAPI: {base}/docs, health: {base}/healthz)",
        f"database: {_redact(settings.resolved_database_url)}",
        f"queue:    {queue}",
    ]
    if paper_robot_id:
        lines.append(f"robot `paper` of team default: {paper_robot_id}")
    if not settings.auth_enabled:
        lines.append("auth is OFF (CDPR_AUTH=off): every request acts as team default, admin")
    elif prepared_token:
        lines += [
            "admin token of team default (generated now, shown once; the previous generated "
            "one is revoked):",
            f"    export CDPR_TOKEN={prepared_token}",
            f"    {banner_curl(base)}",
            "set CDPR_BOOTSTRAP_TOKEN to choose the token yourself; more tokens: "
            "`cdpr-sag keys create --team <team> --scope read|write|admin`",
        ]
    elif settings.bootstrap_token is not None:
        lines += [
            "token: the one in CDPR_BOOTSTRAP_TOKEN (admin, team default); with it in CDPR_TOKEN:",
            *(
                []
                if paper_robot_id
                else [f"    {banner_preset_curl(base)}   # once: registers the `paper` robot"]
            ),
            f"    {banner_curl(base)}",
            "more: `cdpr-sag keys create --team <team> --scope read|write|admin`",
        ]
    else:
        lines.append("tokens: `cdpr-sag keys create --team <team> --scope read|write|admin`")
    typer.echo("\n".join(lines))


def _redact(url: str) -> str:
    from sqlalchemy.engine import make_url

    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not an SQLAlchemy URL (e.g. redis://): hide any password
        _credentials, sep, tail = url.partition("@")
        return ("***@" + tail) if sep else url


def _one_blas_thread() -> None:
    """One BLAS thread for the whole process, set before numpy loads (its threads are the
    parallelism: the compute pool's, the job threads). cdpr.anfis pins BLAS itself, but
    OpenBLAS ignores a limit set from a thread other than the main one, and the service
    computes in threads."""
    for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(variable, "1")


@app.command()
def worker(
    threads: Annotated[int, typer.Option(min=1, help="Worker threads")] = 2,
    parent_pid: Annotated[
        int | None,
        typer.Option(hidden=True, help="Stop when this process (the serve that started it) ends"),
    ] = None,
) -> None:
    """Run one background worker (huey consumer and a reaper) until SIGINT/SIGTERM."""
    from service.jobs.queue import build_huey, make_enqueue
    from workers.reaper import Reaper
    from workers.tasks import bind, create_consumer

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s %(message)s")
    if parent_pid is not None:
        _watch_parent(parent_pid)
    _one_blas_thread()
    from cdpr import compiled

    logging.getLogger(__name__).info("compiled kernels ready in %.2f s", compiled.warm())
    settings = Settings()
    db = _database(settings)
    huey = build_huey(settings)
    bind(huey, settings, db)
    reaper = Reaper(db, settings, make_enqueue(settings, huey), pending=huey.pending_count)
    reaper.start()
    try:
        create_consumer(huey, threads=threads).run()
    finally:
        reaper.stop()
        db.dispose()


Scope = Literal["read", "write", "admin"]
TEAM_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"


@keys_app.command("create")
def keys_create(
    team: Annotated[str, typer.Option(help="Team name (created if missing)")] = "default",
    scope: Annotated[str, typer.Option(help="read, write or admin")] = "read",
    label: Annotated[str, typer.Option(help="What the key is for")] = "",
) -> None:
    """Create a token; it is printed once and stored only as a hash."""
    from service.db import migrate as migrations
    from service.keys import service as keys_service

    if scope not in ("read", "write", "admin"):
        raise typer.BadParameter(
            f"must be read, write or admin, got {scope!r}", param_hint="--scope"
        )
    if not re.fullmatch(TEAM_PATTERN, team):
        raise typer.BadParameter(
            "must be 1 to 64 of letters, digits, `.`, `_`, `-`", param_hint="--team"
        )
    if any(ord(char) < 32 or ord(char) == 127 for char in label):
        raise typer.BadParameter("must not contain control characters", param_hint="--label")
    settings = Settings()
    db = _database(settings)
    try:
        migrations.upgrade(db.engine)
        with db.write_session() as session:
            created = keys_service.create_key(
                session, team_name=team, scope=cast(Scope, scope), label=label
            )
    finally:
        db.dispose()
    typer.echo(f"key {created.key.id} of team {created.team.name!r}, scope {scope}:")
    typer.echo(created.token)


@keys_app.command("list")
def keys_list(
    team: Annotated[str, typer.Option(help="Team name")] = "default",
) -> None:
    """The team's keys (never their tokens)."""
    from service.keys import repository
    from service.keys import service as keys_service
    from service.kit.security import Principal

    db = _existing_database(Settings())
    try:
        with db.read_session() as session:
            found = repository.team_by_name(session, team)
            if found is None:
                typer.echo(f"no team {team!r}", err=True)
                raise typer.Exit(1)
            principal = Principal.system(found.id, found.name)
            for key in keys_service.list_keys(session, principal):
                state = "revoked" if key.revoked_at else "active"
                typer.echo(
                    f"{key.id}  {key.scope:5}  {state:7}  {key.created_at:%Y-%m-%d %H:%M}"
                    f"  {key.label}"
                )
    finally:
        db.dispose()


@keys_app.command("revoke")
def keys_revoke(
    key_id: Annotated[str, typer.Argument(help="Key id (from `keys list`)")],
) -> None:
    """Revoke a key; API processes stop accepting it within CDPR_AUTH_CACHE_SECONDS."""
    from service.keys import service as keys_service

    db = _existing_database(Settings())
    try:
        found = keys_service.revoke_any_key(db, key_id)
    finally:
        db.dispose()
    if not found:
        typer.echo(f"no key {key_id!r}", err=True)
        raise typer.Exit(1)
    typer.echo(f"revoked {key_id}")


from cdpr_cli import client, forward, robots, solve, trajectories  # noqa: E402 (they need `app`'s module loaded)
from cdpr_cli import stream as stream_client  # noqa: E402
from cdpr_cli.models import models_app  # noqa: E402

# `ik -1,0,1`: a negative coordinate is a pose, not an unknown option.
app.command(context_settings={"ignore_unknown_options": True})(solve.ik)
app.command()(forward.fk)
app.command()(client.dataset)
app.command()(client.train)
app.add_typer(client.jobs_app, name="jobs")
app.add_typer(models_app, name="models")
app.add_typer(robots.app, name="robots")
app.add_typer(trajectories.app, name="trajectories")
app.command()(stream_client.stream)


if __name__ == "__main__":
    app()
