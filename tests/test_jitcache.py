"""numba's compiled code is kept in a directory named after a digest of every flightsim/gnc source file
(flightsim/jitcache.py), because numba invalidates a cached function only when its own file changes: the compiled
frame inlines blocks from other files and kept flying an edited block's old law from the cache."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import flightsim
from flightsim import jitcache

ROOT = Path(flightsim.__file__).resolve().parent.parent


def _tree(tmp: Path) -> Path:
    for pkg, name, text in (("flightsim", "kernel.py", "def f(x):\n    return 2 * x\n"),
                            ("gnc", "guidance.py", "def law(q):\n    return q\n")):
        (tmp / pkg).mkdir(parents=True, exist_ok=True)
        (tmp / pkg / name).write_text(text)
    return tmp


def test_an_edit_of_any_source_file_changes_the_directory(tmp_path):
    root = _tree(tmp_path)
    d0 = jitcache.source_digest(root)
    assert jitcache.source_digest(root) == d0                       # unchanged tree: same directory
    law = root / "gnc" / "guidance.py"
    law.write_text(law.read_text().replace("return q", "return 0.5 * q"))   # a callee's file, not the caller's
    d1 = jitcache.source_digest(root)
    assert d1 != d0
    (root / "gnc" / "guidance.py").rename(root / "gnc" / "guidance2.py")   # a renamed file too
    assert jitcache.source_digest(root) not in (d0, d1)


def test_numba_uses_the_directory_of_the_current_sources():
    import numba
    d = Path(numba.config.CACHE_DIR)
    assert d == flightsim.NUMBA_CACHE == Path(os.environ["NUMBA_CACHE_DIR"])
    assert d.name == jitcache.PREFIX + jitcache.source_digest(ROOT)


def test_a_child_process_keeps_the_same_directory():
    out = subprocess.run([sys.executable, "-c", "import flightsim; print(flightsim.NUMBA_CACHE)"],
                         capture_output=True, text=True, check=True, env=dict(os.environ), cwd=ROOT)
    assert Path(out.stdout.strip()) == flightsim.NUMBA_CACHE          # not nested under its parent's directory
