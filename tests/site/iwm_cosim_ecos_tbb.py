"""Lets ecospy find Intel TBB inside this virtual environment, without root or system packages.

ecospy 0.7.2's ``libecosc.so`` needs ``libtbb.so.12`` and does not ship it. The ``tbb`` wheel (in
the test extra) installs it in ``<venv>/lib``, where the dynamic linker does not look. When
``ecospy`` is first imported, this loads that copy by its path; the linker then resolves
``libecosc.so``'s dependency by soname to the library already loaded, whatever the system has
(or lacks) and whatever ``LD_LIBRARY_PATH`` says. No other import is touched.

``make venv`` copies this module and ``iwm-cosim-ecos-tbb.pth`` (which calls :func:`install` at
interpreter start-up) into the environment's site-packages.
"""

from __future__ import annotations

import os
import sys

__all__ = ["LIBRARY", "install", "preload"]

#: the copy the ``tbb`` wheel installs
LIBRARY = os.path.join(sys.prefix, "lib", "libtbb.so.12")


def preload() -> bool:
    """Load :data:`LIBRARY` if it is there; True if it was."""
    if not os.path.isfile(LIBRARY):
        return False
    import ctypes

    ctypes.CDLL(LIBRARY, mode=ctypes.RTLD_GLOBAL)
    return True


class _EcosFinder:
    """A meta-path entry that finds nothing: it only preloads TBB the first time ``ecospy`` is
    looked up, then leaves the import to the usual finders and takes itself off the path."""

    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name == "ecospy":
            if cls in sys.meta_path:
                sys.meta_path.remove(cls)
            preload()
        return None


def install() -> None:
    if sys.platform.startswith("linux") and _EcosFinder not in sys.meta_path:
        sys.meta_path.insert(0, _EcosFinder)
