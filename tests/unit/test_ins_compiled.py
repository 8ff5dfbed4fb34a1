"""The compiled (numba) kernels give the plain numpy path's results to 1e-9, relative, on a whole flight."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from companion.nav import ins_kernels
from companion.nav.ins_ekf import InsEkf
from companion.types import ImuSample
from tests.unit import ins_sim
from tests.unit.test_ins_ekf import BASE

numba = pytest.importorskip("numba", reason="numba is in the dev and fast extras")  # installed with [dev]


def test_compiled_and_plain_paths_agree_to_1e_9() -> None:
    smp, _ = ins_sim.samples(ins_sim.Scenario(duration_s=45.0, wind_ne_mps=(3.0, -1.0), turns=((15.0, 20.0, 0.2),),
                                              gps_jump=(30.0, 32.0, 40.0)))
    runs = []
    for compiled in (False, True):
        ekf = InsEkf(dataclasses.replace(BASE, compiled=compiled))
        assert ekf.kernels.compiled is compiled
        states = []
        for s in smp:
            ekf.update(s)
            if isinstance(s, ImuSample) and ekf.initialised:
                states.append(np.concatenate([ekf.state(), ekf.covariance().ravel()]))
        runs.append(np.array(states))
    plain, fast = runs
    assert plain.shape == fast.shape and plain.shape[0] > 2000
    scale = np.maximum(np.abs(plain), np.abs(fast))
    rel = np.abs(plain - fast) / np.where(scale > 1e-12, scale, 1.0)
    assert float(rel.max()) <= 1e-9
    assert ins_kernels.compiled() is ins_kernels.compiled()  # compiled once per process
