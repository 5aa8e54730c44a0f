"""binpick common code: messages, the bus, geometry shared by the simulator and the services.

Importing the package sets one OpenBLAS thread per process unless the environment says otherwise: every
service is its own process on a shared 2-core machine, and BLAS threads spinning on the small matrices here
cost more than they give (a 1500 x 3 by 3 x 200 product: 2.4 ms with the default threads on a loaded machine,
0.12 ms with one; recognition's preprocessing 0.65 -> 0.45 s CPU). It must run before numpy is imported,
hence here and in the ``services`` and ``sim`` packages' ``__init__``.
"""

import os as _os

_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
