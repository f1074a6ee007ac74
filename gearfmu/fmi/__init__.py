"""FMI 2.0 co-simulation infrastructure of gearfmu (over pythonfmu 0.7.0 and fmpy).

The shipped FMUs (``fmus/``, registered in :data:`gearfmu.fmi.registry.FMUS`) are
:class:`gearfmu.fmi.shell.KernelSlave` definitions: a variable table and the adapter whose
numba kernels are the FMU's logic, run by both backends. An FMU written in Python (a test
FMU, a user's) subclasses :class:`FmuSlave` (pythonfmu backend only)::

    from gearfmu.fmi import FmuSlave, StepDiscard, input_, output, parameter

    class Brake(FmuSlave):
        variables = (
            input_("omega", "AngularVelocity", start=0.0, description="..."),
            output("M", "Torque", depends_on=("omega",), description="..."),
            parameter("M20", "Torque", start=21.14, min=-1e5, max=1e5, description="..."),
        )

        @property
        def M(self):                 # direct feedthrough: computed when read
            return self.M20

Modules
-------
variables
    The declarative variable table (:func:`parameter`, :func:`input_`, :func:`output`).
units
    Unit and quantity catalogues written into modelDescription.xml.
registry
    The one table of the shipped FMUs; :func:`~gearfmu.fmi.registry.load_definition`.
slave
    :class:`FmuSlave`: registration, FMI state machine, range checks, rollback, FMU state,
    and the exception -> FMI status mapping (FMUs written in Python).
shell
    :class:`~gearfmu.fmi.shell.KernelSlave`: the pythonfmu backend of the kernel FMUs (the
    native C layer's logic over the same kernels, compiled in process).
kernel_state
    The GFMUSTAT FMU state bytes of both backends (docs/fmu-state.md).
model_description
    modelDescription.xml from the table.
cbridge
    The C shim that is the FMU binary (C hosts, fmi2Error statuses).
build
    :func:`~gearfmu.fmi.build.build_fmu`, :func:`~gearfmu.fmi.build.build_all`.
numba_cache
    A numba cache location shared by all extractions of an FMU.
process
    :func:`~gearfmu.fmi.process.exit_now` and friends: end a process that loaded FMUs
    without the interpreter-exit abort.
"""
from gearfmu import lazy_api

#: public name -> the module that defines it. Imported on first use, so that a process that
#: only needs a submodule (``gearfmu.fmi.process`` for the command line, the model
#: description of a native FMU) does not import pythonfmu (``slave``).
_API = {
    "FmuSlave": "gearfmu.fmi.slave", "Mode": "gearfmu.fmi.variables",
    "StepDiscard": "gearfmu.fmi.slave",
    "Variable": "gearfmu.fmi.variables", "VariableTable": "gearfmu.fmi.variables",
    "input_": "gearfmu.fmi.variables", "local": "gearfmu.fmi.variables",
    "output": "gearfmu.fmi.variables", "parameter": "gearfmu.fmi.variables",
}
__all__ = list(_API)
__getattr__, __dir__ = lazy_api(__name__, _API, globals())
del lazy_api
