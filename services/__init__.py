"""binpick services: one package per process (router, recorder, recognition, grasp, path, cell)."""

import common  # noqa: F401  (one BLAS thread per process, set before numpy loads: see common/__init__)
