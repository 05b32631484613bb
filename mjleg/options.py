"""Validation helpers shared by the option dataclasses of the pipeline stages.

Options are frozen keyword-only dataclasses; their ``__post_init__`` calls these helpers, which raise
:class:`~mjleg.errors.DesignError` naming the field and the allowed range or choices.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, TypeVar

from mjleg.errors import DesignError
from mjleg.params import check_range

__all__ = ["set_choice", "set_range", "set_flag"]

E = TypeVar("E", bound=StrEnum)


def set_choice(obj: Any, field: str, choices: type[E]) -> None:
    """Coerce ``obj.field`` to the enum ``choices`` in place, or raise naming the field and the choices."""
    value = getattr(obj, field)
    try:
        object.__setattr__(obj, field, choices(value))
    except ValueError:
        raise DesignError(
            f"{type(obj).__name__}.{field} must be one of {[c.value for c in choices]}, got {value!r}"
        ) from None


def set_range(obj: Any, field: str, **kwargs: Any) -> None:
    """Check ``obj.field`` with :func:`~mjleg.params.check_range` (field named as ``Class.field``)."""
    name = f"{type(obj).__name__}.{field}"
    object.__setattr__(obj, field, check_range(name, getattr(obj, field), **kwargs))


def set_flag(obj: Any, field: str) -> None:
    """Require ``obj.field`` to be a bool."""
    if not isinstance(getattr(obj, field), bool):
        raise DesignError(f"{type(obj).__name__}.{field} must be true or false, got {getattr(obj, field)!r}")
