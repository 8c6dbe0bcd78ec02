"""The value buffers' element types, per kind of :data:`cosim.fmi.components.KINDS`.

Values move through one typed buffer per kind: Real as float64, Integer and Boolean as int32
(fmi2Integer, fmi2Boolean), Int64 and UInt64 as 64-bit integers (FMI 3.0). :data:`DTYPE` is the
numpy type of a buffer, :data:`CTYPE` the ctypes type an FMI call fills, :data:`SIZE` the bytes
of one value.

Examples
--------
>>> import ctypes
>>> SIZE["Real"], DTYPE["Integer"].__name__, ctypes.sizeof(CTYPE["UInt64"])
(8, 'int32', 8)
"""

from __future__ import annotations

import ctypes

import numpy as np

CTYPE = {
    "Real": ctypes.c_double,
    "Integer": ctypes.c_int,
    "Boolean": ctypes.c_int,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
}
DTYPE = {
    "Real": np.float64,
    "Integer": np.int32,
    "Boolean": np.int32,
    "Int64": np.int64,
    "UInt64": np.uint64,
}
SIZE = {"Real": 8, "Integer": 4, "Boolean": 4, "Int64": 8, "UInt64": 8}
