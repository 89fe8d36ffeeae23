"""Johnnie's CAN communication matrix: one DBC file per bus (``can0.dbc`` …), written by ``dbc.generate``."""

from pathlib import Path

DBC_DIR = Path(__file__).resolve().parent


def dbc_files() -> list[Path]:
    """The DBC files of the shipped matrix, one per bus, in bus order."""
    return sorted(DBC_DIR.glob("can*.dbc"))
