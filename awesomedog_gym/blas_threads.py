"""One OpenBLAS thread for numpy and scipy in a process that runs the dog.

OpenBLAS, which numpy's and scipy's wheels bundle, splits a large enough matrix product over
one thread per core, and its threads then busy-wait for the next product for up to about 0.1 s.
The package's products are small and frequent (a depth camera's (W x H, 3) ray directions
turned by the camera's rotation each frame, point clouds turned into the world), so there is
nothing to share, and the spinning thread takes the other core from the threads that do the
work: MuJoCo's ray casts (:mod:`awesomedog_gym.raycast`), the native vector env's physics, the
other suite worker. Measured 2026-12-22 on the 2-core VM: Parkour-v0 with its 320x240 depth camera
33 -> 48 steps/s (``benchmarks/blas_threads.py``), the default 320x240 cast 2.38x -> 3.03x a single
``mj_multiRay`` (``benchmarks/raycast.py``; docs/experiments/blas-threads). The results are the same bit for bit:
a product's entries do not depend on how many threads computed them (tests/test_blas_threads.py).

:func:`limit_openblas_threads` runs once when ``awesomedog_gym`` is imported. It leaves the
setting alone where the user chose one (``OPENBLAS_NUM_THREADS`` set). torch's own BLAS (MKL or
its bundled OpenBLAS, with ``torch.set_num_threads``) is not touched: only OpenBLAS libraries
loaded from numpy's and scipy's wheels are.
"""

from __future__ import annotations

import os

#: The environment variable OpenBLAS reads when it loads; set, it is the user's choice and wins.
OPENBLAS_ENV = "OPENBLAS_NUM_THREADS"
#: Where the OpenBLAS builds of numpy's and scipy's wheels live (``numpy.libs``, ``scipy.libs``,
#: ``scipy_openblas64``), told apart from other OpenBLAS copies by their paths.
_WHEEL_DIRS = ("numpy", "scipy")


def limit_openblas_threads() -> bool:
    """Set numpy's and scipy's OpenBLAS to one thread unless ``OPENBLAS_NUM_THREADS`` is set.

    Sets that variable to 1 for libraries loaded later in this process (and its children), and
    limits the copies already loaded through ``threadpoolctl``. Returns whether it changed anything.
    """
    if OPENBLAS_ENV in os.environ:
        return False
    os.environ[OPENBLAS_ENV] = "1"
    from threadpoolctl import ThreadpoolController

    controller = ThreadpoolController()
    for lib in controller.lib_controllers:
        if lib.internal_api == "openblas" and any(part in lib.filepath for part in _WHEEL_DIRS):
            lib.set_num_threads(1)
    return True
