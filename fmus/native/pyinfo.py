"""Print what iwm-cosim's native FMU layer needs to embed this Python (``python pyinfo.py``).

One ``key=value`` per line: ``executable``, ``libpython`` (the shared library to load),
``stdlib``, ``version``, one ``path`` per folder of ``sys.path`` (site-packages and what their
``.pth`` files add), or ``error`` when this Python cannot be embedded. The FMU build writes this
for the building Python into ``resources/iwm_native/python.txt``; with ``IWM_COSIM_PYTHON`` set,
the layer runs this file with that Python instead. Standard library only.
"""

import os
import sys
import sysconfig


def libpython() -> str | None:
    """The shared libpython of this interpreter, or None for a statically linked one."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    names = [sysconfig.get_config_var(k) for k in ("INSTSONAME", "LDLIBRARY")]
    dirs = [sysconfig.get_config_var(k) for k in ("LIBDIR", "LIBPL")] + [os.path.join(sys.base_prefix, "lib")]
    for d in filter(None, dirs):
        for n in filter(None, names):
            if os.path.isfile(os.path.join(d, n)):
                return os.path.join(d, n)
    return None


def main() -> None:
    lines = [f"executable={sys.executable}", f"version={sys.version.split()[0]}"]
    lines.append(f"stdlib={sysconfig.get_path('stdlib')}")
    lib = libpython()
    if lib:
        lines.append(f"libpython={lib}")
    else:
        lines.append(f"error={sys.executable} has no shared libpython (it was built without --enable-shared)")
    # sys.path[0] is this script's folder, not the interpreter's
    lines += [f"path={p}" for p in sys.path[1:] if os.path.isdir(p)]
    sys.stdout.buffer.write(("\n".join(lines) + "\n").encode("utf-8", "surrogateescape"))


if __name__ == "__main__":
    main()
