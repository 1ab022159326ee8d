"""lentis's benchmarks: ``python benchmarks/run.py`` (see run.py).

Importing the package pins numpy's OpenBLAS to one thread before numpy loads:
its idle threads spin after every call, and on a 2-core machine they took a
core from the kernel being timed (an OpenBLAS thread server was a tenth of a
profile of the blob benchmark).
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
