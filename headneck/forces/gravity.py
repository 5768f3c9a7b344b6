"""Gravity as a force contributor (joint-space generalized force [N m]).
"""

from __future__ import annotations


import numpy as np
import pinocchio as pin

from ..dynamics.field import FieldModel
from ..dynamics.fused import CompiledTerm
from ..dynamics.partials import Partials

__all__ = ['Gravity']


class Gravity:
    """Generalized forces ``−g(θ)`` [N m] of a uniform acceleration field, by default the model file's gravity.

    Pinocchio's ``computeGeneralizedGravity`` with the field as an argument
    (:meth:`headneck.dynamics.field.FieldModel.at`) on the system's field workspace, which the system hands
    over when it is built (:meth:`use_field_model`; a contributor used alone makes its own). The field may vary
    in time: ``field(t)`` [m/s², ground frame], e.g. the d'Alembert field ``−a_T1(t)`` of a translating torso
    (:class:`headneck.forces.torso.BaseAcceleration`).

    Parameters
    ----------
    model : HeadNeckModel
    field : callable, optional
        ``field(t) -> (3,)`` for a scalar ``t`` [s] and ``(n, 3)`` for a 1-D ``t`` [m/s²]; default the
        model file's (constant) gravity.
    """

    n_states = 0

    def __init__(self, model, field=None):
        self._pin_model = model.pin_model
        self._fm = None  # the field workspace (:meth:`use_field_model`, or its own on first use)
        self._data = None
        self._gravity = np.array(model.pin_model.gravity.linear, float)
        self._field = field

    def use_field_model(self, field_model):
        """Evaluate on ``field_model`` (:class:`headneck.dynamics.field.FieldModel`, the system's workspace),
        with a Data of its own."""
        self._fm = field_model
        self._data = field_model.create_data()

    def field(self, t):
        """The field [m/s²], ground frame, at ``t`` [s]: (3,) for a scalar, (n, 3) for a 1-D ``t``."""
        if self._field is not None:
            return np.asarray(self._field(t), float)
        return self._gravity.copy() if np.ndim(t) == 0 else np.tile(self._gravity, (len(t), 1))

    def _model_at(self, t):
        if self._fm is None:
            self.use_field_model(FieldModel(self._pin_model))
        return self._fm.at(self._field(t) if self._field is not None else self._gravity)

    def __call__(self, snap, state):
        return -pin.computeGeneralizedGravity(self._model_at(snap.t), self._data, snap.theta), None

    def compiled_term(self):
        """The ``"uniform_field"`` form of :meth:`__call__` (:mod:`headneck.dynamics.fused`): the field [m/s²] at
        ``t``, applied by the system's ``nonLinearEffects``."""
        gravity, field = self._gravity, self._field
        return CompiledTerm("uniform_field", (), inputs=(lambda t: gravity) if field is None else
                            (lambda t: np.asarray(field(t), float)), constant=field is None)

    def loads(self, snap, state):
        """None: RNEA applies the field itself (with :meth:`field`, see :mod:`headneck.simulation.outputs`)."""
        return None, None

    def partials(self, snap, state):
        """``∂τ/∂θ = −∂g/∂θ`` from Pinocchio's ``computeGeneralizedGravityDerivatives``."""
        pm = self._model_at(snap.t)
        return Partials(tau_theta=-pin.computeGeneralizedGravityDerivatives(pm, self._data, snap.theta))
