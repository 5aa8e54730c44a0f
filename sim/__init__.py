"""The simulated hardware: the MuJoCo cell behind the contract a real arm and LRF would meet."""

import common  # noqa: F401  (one BLAS thread per process, set before numpy loads: see common/__init__)
