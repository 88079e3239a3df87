"""Test-session set-up that must come before galton (and Numba) are imported.

Numba's on-disk cache (``cache=True``) is keyed on the file of the function it compiled, not
on the files whose ``@njit`` functions it inlined: after an edit of ``contact.py`` or
``events.py``, ``dem/kernel.py`` would still load its old machine code, and the tests would
test old physics. The tests therefore use a cache folder keyed on the hash of every galton
source file, so any edit compiles afresh; older folders are removed.
"""

import hashlib
import os
import shutil
from pathlib import Path

_SOURCES = Path(__file__).parent / "src" / "galton"
_CACHES = Path(__file__).parent / ".numba-cache"


def _source_key():
    digest = hashlib.sha256()
    for path in sorted(_SOURCES.rglob("*.py")):
        digest.update(path.relative_to(_SOURCES).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


if "NUMBA_CACHE_DIR" not in os.environ:
    _folder = _CACHES / _source_key()
    if _CACHES.is_dir():
        for old in _CACHES.iterdir():
            if old != _folder:
                shutil.rmtree(old, ignore_errors=True)
    os.environ["NUMBA_CACHE_DIR"] = str(_folder)  # subprocesses (the CLI tests) inherit it
