"""Primitive collision shapes (box, cylinder, sphere) shared by the robots, the scene and the world."""

from __future__ import annotations

import math
from dataclasses import dataclass

from bus.errors import GeobdiError

__all__ = ["Shape", "ShapeError"]

_ARITY = {"box": 3, "cylinder": 2, "sphere": 1}


class ShapeError(GeobdiError):
    """A shape has an unknown kind or a wrong number of (positive) dimensions."""

    def __init__(self, kind: str, size: tuple[float, ...], problem: str) -> None:
        self.kind = kind
        self.size = size
        super().__init__(f"shape {kind}{tuple(size)}: {problem}")


@dataclass(frozen=True, slots=True)
class Shape:
    """A primitive centred on its body frame.

    kind "box": size = (x, y, z) full side lengths in m; "cylinder": size = (radius, length) with the
    axis along z; "sphere": size = (radius,).
    """

    kind: str
    size: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in _ARITY:
            raise ShapeError(self.kind, self.size, f"unknown kind, expected one of {sorted(_ARITY)}")
        size = tuple(float(s) for s in self.size)
        if len(size) != _ARITY[self.kind]:
            raise ShapeError(self.kind, size, f"needs {_ARITY[self.kind]} dimension(s)")
        if any(not (s > 0.0) or math.isinf(s) for s in size):
            raise ShapeError(self.kind, size, "dimensions must be positive and finite")
        object.__setattr__(self, "size", size)

    @staticmethod
    def box(x_m: float, y_m: float, z_m: float) -> "Shape":
        return Shape("box", (x_m, y_m, z_m))

    @staticmethod
    def cylinder(radius_m: float, length_m: float) -> "Shape":
        return Shape("cylinder", (radius_m, length_m))

    @staticmethod
    def sphere(radius_m: float) -> "Shape":
        return Shape("sphere", (radius_m,))

    def volume_m3(self) -> float:
        if self.kind == "box":
            x, y, z = self.size
            return x * y * z
        if self.kind == "cylinder":
            r, h = self.size
            return math.pi * r * r * h
        (r,) = self.size
        return 4.0 / 3.0 * math.pi * r**3

    def bounding_radius_m(self) -> float:
        """Radius of a sphere about the body origin that contains the shape (for conservative bounds)."""
        if self.kind == "box":
            return 0.5 * math.sqrt(sum(s * s for s in self.size))
        if self.kind == "cylinder":
            r, h = self.size
            return math.sqrt(r * r + 0.25 * h * h)
        return self.size[0]
