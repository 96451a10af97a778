"""Which code made a dataset: stored with every episode and every set of labels."""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
from pathlib import Path


@functools.cache
def code_version() -> str:
    """The package version plus a fingerprint of its Python sources, e.g. `0.1.0+src.1a2b3c4d`:
    two datasets with the same string were made by the same code."""
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for source in sorted(package.rglob("*.py")):
        digest.update(source.relative_to(package).as_posix().encode())
        digest.update(source.read_bytes())
    try:
        version = importlib.metadata.version("acp_drake")
    except importlib.metadata.PackageNotFoundError:
        version = "0"
    return f"{version}+src.{digest.hexdigest()[:8]}"
