"""mecanav: a four-Mecanum-wheeled robot that tracks paths and avoids obstacles seen by sonars."""

__version__ = "0.1.0"

from mecanav import kernel_cache as _kernel_cache

_kernel_cache.check()  # before any kernel is loaded from numba's disk cache
