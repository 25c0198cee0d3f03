"""Versions of one model side by side: their metrics, training curves and positioning error,
ranked within each physics."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from service.db.tables import ModelVersion, iso
from service.kit.errors import NotFound
from service.kit.security import Principal
from service.models import repository
from service.models.metrics import MEASURES
from service.models.reading import gate_of, get_model, physics_key, score_of

RANK_MEASURES = ("p99", "max")


def compare(
    session: Session, principal: Principal, name: str, numbers: Sequence[int]
) -> dict[str, Any]:
    """The versions' metrics side by side (lists indexed like ``numbers``)."""
    wanted = list(dict.fromkeys(numbers))
    model = get_model(session, principal, name)
    rows = {
        row.version: row for row in repository.versions(session, model_id=model.id, numbers=wanted)
    }
    missing = [n for n in wanted if n not in rows]
    if missing:
        raise NotFound(f"model {name!r} has no version {', '.join(map(str, missing))}")
    ordered = [rows[n] for n in wanted]
    splits = sorted(
        {split for row in ordered for split in (row.metrics or {}) if split != "position_error"}
    )
    metrics: dict[str, dict[str, list[Any]]] = {}
    mean: dict[str, dict[str, list[float | None]]] = {}
    for split in splits:
        metrics[split], mean[split] = {}, {}
        for measure in MEASURES:
            columns = [(row.metrics or {}).get(split, {}).get(measure) for row in ordered]
            metrics[split][measure] = columns
            mean[split][measure] = [_mean(column) for column in columns]
    return {
        "name": model.name,
        "versions": wanted,
        "source": [row.source for row in ordered],
        "created_at": [iso(row.created_at) for row in ordered],
        "dataset_id": [row.dataset_id for row in ordered],
        "physics": [row.physics for row in ordered],
        "history": [_curves(row.history) for row in ordered],
        "settings": [row.settings for row in ordered],
        "metrics": metrics,
        "mean": mean,
        **ranking(ordered),
    }


def ranking(ordered: Sequence[ModelVersion]) -> dict[str, list[Any]]:
    """The versions' positioning error side by side, ranked within each physics (only versions
    of the same `cable_model/tension_method/statics` compete): by the surrogate's p99 on the
    scored poses, then its max; `best` marks rank 1 of each physics (null rank: not scored)."""
    scores = [score_of(row) for row in ordered]
    keys = [physics_key(row.physics) for row in ordered]
    measured: list[tuple[float, float] | None] = []
    for scored in scores:
        surrogate = (
            (scored or {}).get("poses", {}).get("surrogate")
            if (scored or {}).get("status") == "scored"
            else None
        )
        if surrogate is None or any(surrogate.get(m) is None for m in RANK_MEASURES):
            measured.append(None)
        else:
            measured.append((float(surrogate["p99"]), float(surrogate["max"])))
    rank: list[int | None] = [None] * len(ordered)
    for key in dict.fromkeys(keys):
        members = sorted(
            (i for i, k in enumerate(keys) if k == key and measured[i] is not None),
            key=lambda i: measured[i],  # type: ignore[arg-type,return-value]
        )
        for place, index in enumerate(members, start=1):
            rank[index] = place
    return {
        "physics_key": keys,
        "position_error": scores,
        "gate": [gate_of(row) for row in ordered],
        "rank": rank,
        "best": [value == 1 for value in rank],
    }


def _curves(history: dict[str, Any] | None) -> dict[str, Any] | None:
    """The training curves of a version: per epoch the mean over cables of the training and
    checking RMSE, and per cable the epoch whose parameters were kept (1-based)."""
    if not history or not history.get("train_rmse"):
        return None
    train = np.asarray(history["train_rmse"], dtype=np.float64)
    check = history.get("check_rmse")
    best = history.get("best_epoch")
    return {
        "train_rmse_mean": train.reshape(len(train), -1).mean(axis=1).tolist(),
        "check_rmse_mean": None
        if check is None
        else np.asarray(check, dtype=np.float64).reshape(len(train), -1).mean(axis=1).tolist(),
        "best_epoch": None if best is None else (np.atleast_1d(best).astype(int) + 1).tolist(),
    }


def _mean(values: list[float | None] | None) -> float | None:
    if not values or any(v is None for v in values):
        return None
    return float(np.mean(np.asarray(values, dtype=np.float64)))
