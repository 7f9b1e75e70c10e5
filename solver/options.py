"""Checking the options a caller hands ``solve``: each method's options are one dataclass, checked on creation."""
from __future__ import annotations

import dataclasses
import math
from typing import Any, TypeVar

T = TypeVar("T")


class SolverInputError(ValueError):
    """An argument ``solve`` cannot use: an unknown method or option, a value out of range, a wrong shape."""


def options_from(cls: type[T], given: dict[str, Any], method: str) -> T:
    """``cls(**given)``, refusing keys that are not fields of ``cls`` with a SolverInputError naming them."""
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise SolverInputError(f"unknown option{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                               f"for method {method!r}; its options are: {', '.join(names)}")
    return cls(**given)


def check_positive(options: Any, name: str) -> None:
    """SolverInputError unless ``options.<name>`` is a finite number > 0."""
    value = getattr(options, name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise SolverInputError(f"{name} must be a positive number, got {value!r}")


def check_positive_int(options: Any, name: str) -> None:
    """SolverInputError unless ``options.<name>`` is an integer >= 1."""
    value = getattr(options, name)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SolverInputError(f"{name} must be a positive integer, got {value!r}")
