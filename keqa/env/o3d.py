"""open3d, imported with the libusb it links against.

open3d-cpu's pybind module needs libusb-1.0 at load time; Debian machines without the
libusb-1.0-0 package get it from the ``libusb-package`` wheel, loaded globally first.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from functools import lru_cache

from keqa.errors import KeqaError


@lru_cache(maxsize=None)
def open3d():
    if ctypes.util.find_library("usb-1.0") is None:
        try:
            import libusb_package
        except ImportError:
            raise KeqaError("open3d needs libusb-1.0, which is not installed",
                            hint="pip install libusb-package (or apt-get install libusb-1.0-0)") from None
        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
    try:
        import open3d as o3d
    except ImportError as e:
        raise KeqaError(f"open3d cannot be imported: {e}", hint="pip install open3d-cpu==0.20.0") from None
    return o3d
