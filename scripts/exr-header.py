#!/usr/bin/env python3
"""Prints an EXR's header (channel list included) as JSON, read by OpenEXR's own library (the
`OpenEXR` Python bindings): the second reader the tests check weavelight's EXRs with.

Usage: scripts/exr-header.py FILE.exr
"""
import json
import sys

import OpenEXR


def plain(value):
    """A header value as JSON: matrices and tuples as lists, bytes as text."""
    if hasattr(value, "xSampling"):
        return {"name": value.name, "pLinear": bool(value.pLinear)}
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    return str(value)


with OpenEXR.File(sys.argv[1]) as exr:
    header = {key: plain(value) for key, value in exr.header().items()}
print(json.dumps(header))
