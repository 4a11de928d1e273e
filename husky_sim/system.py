"""System libraries that Python packages load when imported, and what to say when one is missing.

`scripts/system-deps.sh` installs them before set-up (`make setup`, `.ci/run`). A user who
installed the wheel by hand may still lack one: then `import open3d` fails with
"libusb-1.0.so.0: cannot open shared object file". The CLI turns such an error into one line
naming the Debian/Ubuntu package to install, and exit code 2, instead of a traceback.
"""

from __future__ import annotations

import re
from types import ModuleType

from husky_sim.errors import InputError

# Shared object -> the Debian/Ubuntu package that provides it.
DEBIAN_PACKAGES = {
    "libusb-1.0.so.0": "libusb-1.0-0",
    "libEGL.so.1": "libegl1 libegl-mesa0",
    "libGL.so.1": "libgl1 libgl1-mesa-dri",
    "libOpenGL.so.0": "libopengl0",
    "libGLdispatch.so.0": "libglvnd0",
    "libOSMesa.so.8": "libosmesa6",
    "libgomp.so.1": "libgomp1",
    "libX11.so.6": "libx11-6",
}

_MISSING = re.compile(r"([\w.+-]+\.so(?:\.[\w.]+)?): cannot open shared object file")


class SystemLibraryError(InputError):
    """A shared library that a Python package needs is not installed (one line, exit 2)."""


def missing_library(error: BaseException) -> str | None:
    """The shared object an ImportError/OSError says it could not open, or None."""
    found = _MISSING.search(str(error))
    return found.group(1) if found else None


def system_library_error(error: BaseException, needed_by: str = "") -> SystemLibraryError | None:
    """The one-line error for a missing shared library behind `error`; None if it is not one."""
    library = missing_library(error)
    if library is None:
        return None
    package = DEBIAN_PACKAGES.get(library)
    install = (
        f"install it with: sudo apt-get install -y {package}"
        if package
        else "install the package that provides it with your package manager"
    )
    who = f" (needed by {needed_by})" if needed_by else ""
    return SystemLibraryError(f"system library {library} is missing{who}; {install}")


def import_open3d() -> ModuleType:
    """`import open3d` (for .pcd / .ply files), a missing system library as SystemLibraryError."""
    try:
        import open3d
    except (ImportError, OSError) as error:
        converted = system_library_error(error, "open3d")
        if converted is None:
            raise
        raise converted from None
    return open3d
