"""Native FMUs: the same numba kernels compiled ahead of time, no Python at run time.

* :mod:`.spec`: what an FMU definition adds for the native backend (:class:`NativeSpec`,
  its adapter registry) and the kernel ABI;
* :mod:`.compile`: numba ``cfunc`` -> LLVM IR -> one object for a baseline CPU (llvmlite);
* ``runtime.c``: numba's allocator on malloc/free, its Python error path as a flag;
* :mod:`.codegen` + ``fmi2_layer.c``: the FMI 2.0 co-simulation layer, generic C plus one
  generated header per FMU from its variable table;
* :mod:`.build`: link (``cc``) and package the FMU.
"""
from .spec import Layout, NativeSpec, adapter_for

__all__ = ["Layout", "NativeSpec", "adapter_for"]
