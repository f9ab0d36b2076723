"""The macro-actions of paper §III-B-2 in canonical form (``edgesched/schemas/macro_actions.json``)::

    {"type": "transfer_rb", "src_vehicle": 4, "src_link": "v2i",
     "dst_vehicle": 17, "dst_link": "g2a", "n_cells": 2}
    {"type": "update_power", "vehicle": 17, "link": "g2a", "power_dbm": 23}

Every macro stage proposes actions in this form; the deterministic checker validates them.
"""

from __future__ import annotations

import json
from functools import lru_cache
from importlib import resources
from typing import Any

SCHEMA_FILE = "macro_actions.json"
TRANSFER, POWER = "transfer_rb", "update_power"
TRANSFER_FIELDS = ("type", "src_vehicle", "src_link", "dst_vehicle", "dst_link", "n_cells")
POWER_FIELDS = ("type", "vehicle", "link", "power_dbm")


@lru_cache(maxsize=1)
def _schema_text() -> str:
    return resources.files("edgesched.schemas").joinpath(SCHEMA_FILE).read_text(encoding="utf-8")


def actions_schema() -> dict[str, Any]:
    """The schema of a list of canonical actions, as a fresh dict."""
    return json.loads(_schema_text())
