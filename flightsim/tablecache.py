"""Disk cache of precomputed tables (the second process that builds the same model loads it instead).

``@disk_cached("name", sources)`` on a pure function whose arguments pickle: the result is stored under a key made
of the pickled arguments and the bytes of the source files that compute it (``sources``: module file names; an
edit of one invalidates the table), and of the numpy version. The directory is ``$FLIGHTSIM_CACHE_DIR``, else
``flightsim/__pycache__/tables`` (where numba keeps its compiled code); ``FLIGHTSIM_CACHE_DIR=off`` disables the
cache. A table that cannot be read is computed again; one that cannot be written is just not cached.
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
from pathlib import Path

import numpy as np


def cache_dir() -> Path | None:
    d = os.environ.get("FLIGHTSIM_CACHE_DIR")
    if d == "off":
        return None
    return Path(d) if d else Path(__file__).resolve().parent / "__pycache__" / "tables"


def disk_cached(name: str, sources=()):
    """Decorator: cache the function's (picklable) result on disk, keyed on its arguments and ``sources``."""
    def deco(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kwargs):
            d = cache_dir()
            if d is None:
                return fn(*args, **kwargs)
            try:
                h = hashlib.sha256(pickle.dumps((args, sorted(kwargs.items())), protocol=4))
                for s in sources:
                    h.update(Path(s).read_bytes())
                h.update(np.__version__.encode())
                path = d / f"{name}-{h.hexdigest()[:32]}.pkl"
            except Exception:  # noqa: BLE001 - arguments that do not pickle: no cache
                return fn(*args, **kwargs)
            try:
                with open(path, "rb") as f:
                    return pickle.load(f)
            except Exception:  # noqa: BLE001 - missing or unreadable: compute again
                pass
            out = fn(*args, **kwargs)
            try:
                d.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".{os.getpid()}.tmp")
                with open(tmp, "wb") as f:
                    pickle.dump(out, f, protocol=4)
                os.replace(tmp, path)
            except OSError:
                pass
            return out
        wrapper.uncached = fn
        return wrapper
    return deco
