"""The uniform acceleration field as an argument of Pinocchio's algorithms, on one workspace per system.

Pinocchio reads the field of ``rnea``, ``nonLinearEffects`` and the gravity algorithms from
``Model.gravity``. :class:`headneck.model.HeadNeckModel`'s ``pin_model`` is the constant model and is never
changed; a :class:`FieldModel` is the one workspace copy a :class:`~headneck.dynamics.system.HeadNeckSystem`
holds beside its Data (as Pinocchio's Model/Data split: one per worker), and every call that depends on the
field passes it through :meth:`FieldModel.at` (the field ``[m/s², ground frame]`` is set on the workspace right
before that call, so the users sharing it — the system's Coriolis/centrifugal terms and RNEA derivatives at zero
field, the :class:`~headneck.forces.gravity.Gravity` contributors at theirs, the derived outputs' RNEA at the sum
of them — never see each other's field). Before, each of them kept its own copy of the model that differed only
in gravity.

A contributor that evaluates a field takes the system's workspace through an optional method
``use_field_model(field_model)``, which the system calls once when it is built.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["FieldModel", "ZERO_FIELD"]

#: No field [m/s²]: Coriolis and centrifugal terms only (gravity is a contributor of its own).
ZERO_FIELD = np.zeros(3)


class FieldModel:
    """The workspace copy of a constant Pinocchio model on which each call sets its own uniform field.

    Parameters
    ----------
    pin_model : pinocchio.Model
        The constant model (copied once; the original is never changed).
    """

    def __init__(self, pin_model):
        self._pm = pin.Model(pin_model)

    @property
    def model(self):
        """The workspace model, for algorithms the field does not enter (``crba``, kinematics)."""
        return self._pm

    def at(self, field):
        """The workspace model with the uniform field ``field`` (3,) [m/s², ground frame] set, for the call
        that follows."""
        self._pm.gravity.linear = field
        return self._pm

    def fixed(self, field):
        """A private copy of the workspace model with the uniform field ``field`` (3,) [m/s², ground frame] set once,
        for a caller whose field never changes (the compiled right-hand side under gravity alone): the per-call
        setting of :meth:`at` saved, at the memory of one more model."""
        pm = pin.Model(self._pm)
        pm.gravity.linear = np.asarray(field, float)
        return pm

    def create_data(self):
        """A new Pinocchio Data of the model (one per user: the workspace is shared, the Data is not)."""
        return self._pm.createData()
