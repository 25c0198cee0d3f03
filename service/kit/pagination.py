"""``limit``/``offset`` pages of a list route: one query parameter pair, one count, one answer.

Every list route answers ``{items, total, limit, offset}``; ``total`` counts every row of the
query, ``items`` holds rows ``offset .. offset + limit - 1`` in the query's order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, Query
from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

DEFAULT_LIMIT = 100
MAX_LIMIT = 500
MAX_OFFSET = 10**9


@dataclass(frozen=True)
class PageParams:
    limit: int = DEFAULT_LIMIT
    offset: int = 0

    def answer(self, items: list[Any], total: int) -> dict[str, Any]:
        """The body of a list route."""
        return {"items": items, "total": total, "limit": self.limit, "offset": self.offset}


async def page_params(
    limit: Annotated[int, Query(ge=1, le=MAX_LIMIT, description="Items per page")] = DEFAULT_LIMIT,
    offset: Annotated[int, Query(ge=0, le=MAX_OFFSET, description="Items skipped")] = 0,
) -> PageParams:
    return PageParams(limit=limit, offset=offset)


Page = Annotated[PageParams, Depends(page_params)]


def paginate(session: Session, query: Select[Any], page: PageParams) -> tuple[list[Any], int]:
    """One page of ``query``'s rows and how many rows it has in all.

    A query of one column (an ORM entity, say) gives its values, a query of several gives
    rows; the count is of the query itself (as a subquery), so it can never disagree with it.
    """
    total = session.scalar(select(func.count()).select_from(query.order_by(None).subquery()))
    result = session.execute(query.limit(page.limit).offset(page.offset))
    rows = result.scalars().all() if len(query.column_descriptions) == 1 else result.all()
    return list(rows), int(total or 0)
