"""The unit in brackets in the docstrings of the rigid-body tree's passes and response (TEAM/STYLE rule: "the unit
in brackets in every docstring"): every function or method of :mod:`headneck.simulation.tree_dynamics`,
:mod:`~headneck.simulation.tree_kernels` and :mod:`~headneck.simulation.tree_response_kernels` whose docstring
names a physical quantity of the tree (a wrench, torque, acceleration, twist, inertia, mass matrix or generalized
force) gives at least one unit in brackets."""

from __future__ import annotations

import inspect
import re

import pytest

from headneck.simulation import tree_dynamics, tree_kernels, tree_lanes, tree_response_kernels

MODULES = (tree_dynamics, tree_kernels, tree_lanes, tree_response_kernels)
QUANTITY = re.compile(r"wrench|acceleration|inertia|torque|mass matrix|generalized force|twist", re.IGNORECASE)
#: a bracket holding an SI unit symbol (kg, N, m, rad, s) or the dimensionless [1]
UNIT = re.compile(r"\[(?:1|[^\]]*(?:\bkg\b|\bN\b|\bm\b|\brad\b|\bs\b|/s)[^\]]*)\]")


def _documented(module):
    for name, obj in vars(module).items():
        obj = getattr(obj, "py_func", obj)  # a helper numba compiled (and rebound) in this process
        if inspect.isfunction(obj) and obj.__module__ == module.__name__:
            yield f"{module.__name__}.{name}", obj
        elif inspect.isclass(obj) and obj.__module__ == module.__name__:
            for attr, member in vars(obj).items():
                member = getattr(member, "fget", member)
                if inspect.isfunction(member):
                    yield f"{module.__name__}.{name}.{attr}", member


def test_the_unit_pattern_tells_a_unit_from_a_shape_or_an_index():
    assert UNIT.search("the wrench [N, N m]") and UNIT.search("``g`` = G [1]") and UNIT.search("[m/s², rad/s²]")
    assert not UNIT.search("``resp[1 + r]`` (6, n)") and not UNIT.search("``keep[0]``, ``ic[:, keep[1:3]]``")


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__.rsplit(".", 1)[1])
def test_the_tree_docstrings_that_name_a_quantity_give_its_unit(module):
    found = list(_documented(module))
    assert len(found) >= 4  # the functions are seen (compiled ones through their numba dispatchers too)
    missing = [name for name, fn in found
               if QUANTITY.search(inspect.getdoc(fn) or "") and not UNIT.search(inspect.getdoc(fn) or "")]
    assert missing == []
