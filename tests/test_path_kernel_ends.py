"""The right-hand side's muscle paths split by the segment end a joint moves (``path_kernel_ends``, c8bc3ce) give the
same bytes as the kernel they replaced (``path_kernel_sparse``, every relative joint of a segment), sign bits of zeros
included, in both couplings: the terms left out are exact zeros of the other end's Jacobian, so leaving them out
changes no bit (the trajectories' bit-identity across that change rests on it; the twin tests compare at 1e-12 only,
so a reordering of the sums would pass them); and the reduced mass matrix's interleaved row sums (``gram_row``) keep
each entry's order of additions."""

import numpy as np
import pytest

from headneck import compiled
from headneck.io.case import parse_case
from headneck.model import load_model

if not compiled.enabled():
    pytest.skip("the compiled kernels are off (HEADNECK_NO_NUMBA or no numba)", allow_module_level=True)

from headneck.dynamics import _compiled_paths as paths  # noqa: E402
from headneck.dynamics import fused  # noqa: E402
from headneck.simulation import build_system, initial_state  # noqa: E402

CASE = '[muscles]\nexcitation = 0.2\n[impact]\nlocation = "ALE"\ntype = "IVI"\n[simulation]\nt_end = 0.02\n'


@pytest.mark.parametrize("coupling", ["coupled", "free"])
def test_split_path_loop_equals_the_full_one_bit_for_bit(coupling):
    case = parse_case(CASE)
    system = build_system(case, model=load_model("hyoid", coupling=coupling))
    x0 = initial_state(system, case)
    pb, pl, sf, st, sm = (np.ascontiguousarray(a) for a in system._fused._m_params[0])
    n = system.muscles.n
    seg_runs, m_runs, runs = fused.relative_columns(system._support, pb, sf, st, sm, n)
    b_runs, a_runs, end_runs = fused.end_columns(system._support, pb, sf, st)
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = x0.copy()
        x[:system.nq] += rng.uniform(-0.5, 0.5, system.nq)  # [rad]
        x[system.nq:2 * system.nq] = rng.normal(scale=5.0, size=system.nq)  # [rad/s]
        snap = system.snapshot(0.0, x)
        rot, org, jac = (np.ascontiguousarray(a) for a in (snap.rot, snap.org, snap.jac))
        thd = np.ascontiguousarray(snap.theta_dot)
        out = []
        for split in (True, False):
            length, speed = np.full(n, np.nan), np.full(n, np.nan)
            dl = np.full((n, jac.shape[2]), np.nan)
            if split:
                paths.path_kernel_ends(rot, org, jac, pb, pl, sf, st, sm, b_runs, a_runs, end_runs, m_runs, runs, thd,
                                       length, dl, speed, np.empty((len(pb), 3)), np.empty((len(pb), 3)))
            else:
                paths.path_kernel_sparse(rot, org, jac, pb, pl, sf, st, sm, seg_runs, m_runs, runs, thd, length, dl,
                                         speed)
            out.append((length, dl, speed))
        for new, old in zip(*out):
            assert np.all(np.isfinite(new))
            assert new.tobytes() == old.tobytes()


def test_gram_row_sums_each_entry_in_its_stated_order():
    """The reduced mass matrix's rows (``gram_row``, the right-hand side's ``M_r = Gᵀ M G``) equal, bit for bit, each
    entry summed from 0.0 over column i's rows outer and column j's rows inner (its docstring's order; the order the
    trajectories were computed in before its sums were interleaved, c8bc3ce), upper triangle of ``a`` read."""
    from headneck.dynamics._compiled_solve import gram_row

    rng = np.random.default_rng(3)
    G = rng.normal(size=(24, 6)) * (rng.random((24, 6)) < 0.3)
    a = rng.normal(size=(24, 24))
    a = a + a.T
    g_ptr, g_rows = fused.column_rows(G)
    for i in range(6):
        out = np.full(6, np.nan)
        gram_row(G, g_ptr, g_rows, a, i, i, True, out)
        for j in range(i, 6):
            s = 0.0
            for k in g_rows[g_ptr[i]:g_ptr[i + 1]]:
                for m in g_rows[g_ptr[j]:g_ptr[j + 1]]:
                    s += G[k, i] * (a[k, m] if k <= m else a[m, k]) * G[m, j]
            assert out[j] == s and np.signbit(out[j]) == np.signbit(s)
