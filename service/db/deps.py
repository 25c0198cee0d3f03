"""Typed dependencies of the storage: the app's database and a session per request."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from service.db.engine import Database
from service.kit.state import StateKey

DATABASE: StateKey[Database] = StateKey("database")


def database_of(request: Request) -> Database:
    """The app's database (for the dependencies of other layers, which take the request)."""
    return DATABASE.of(request.app)


async def get_database(request: Request) -> Database:
    return database_of(request)


def get_read_session(request: Request) -> Iterator[Session]:
    session = database_of(request).read_session()
    try:
        yield session
    finally:
        session.close()


def get_write_session(request: Request) -> Iterator[Session]:
    """A session whose first statement begins an IMMEDIATE transaction (on SQLite)."""
    session = database_of(request).write_session()
    try:
        yield session
    finally:
        session.close()


DatabaseDep = Annotated[Database, Depends(get_database)]
SessionDep = Annotated[Session, Depends(get_read_session)]
WriteSessionDep = Annotated[Session, Depends(get_write_session)]
