"""The exported JSON Schemas (schemas/json/) as validators, one per message, made once: an
independent check of what crossed the bus (imported as `schema_validators`: pytest puts tests/
on the path)."""

from __future__ import annotations

import json
from functools import cache

import jsonschema

from schemas.export import JSON_DIR


@cache
def validator(stem: str) -> jsonschema.Draft202012Validator:
    """The validator of `schemas/json/<stem>.schema.json`."""
    return jsonschema.Draft202012Validator(json.loads((JSON_DIR / f"{stem}.schema.json").read_text()))
