"""``python -m motionstyle``."""

from .cli import run

run()
