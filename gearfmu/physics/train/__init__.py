"""The flexible geared train of paper section 4 (Fig. 2, Table 1).

:mod:`.shaft`: beam finite elements (eq. 21) and the train geometry; :mod:`.cms`: component mode
synthesis in Craig-Chang form (eqs. 22-24); :mod:`.kernels`: the numba right-hand side of the
reduced and complete trains; :mod:`.model`: :class:`ReducedTrain`, :class:`CompleteTrain`,
:func:`train_modes`. The model classes are imported lazily (they import the integrator,
which imports the kernels).
"""
_PUBLIC = ("TrainParams", "TrainModel", "ReducedTrain", "CompleteTrain", "TRAIN_OUTPUTS",
           "train_modes")
__all__ = list(_PUBLIC)


def __getattr__(name):
    if name in _PUBLIC:
        from gearfmu.physics.train import model
        return getattr(model, name)
    raise AttributeError(name)
