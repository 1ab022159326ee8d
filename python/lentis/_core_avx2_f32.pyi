# The same bindings as lentis._core (tools/stubs.py).
from ._core import *
