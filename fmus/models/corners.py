"""The four corners of the car, in the order of every per-corner array and name: front left,
front right, rear left, rear right (docs/conventions.md). A module of its own, importing nothing,
so that the study layer names them without loading the physics."""

__all__ = ["CORNERS", "CORNER_NAMES"]

CORNERS = ("fl", "fr", "rl", "rr")
CORNER_NAMES = {"fl": "front left", "fr": "front right", "rl": "rear left", "rr": "rear right"}
