"""The kernel-dispatch study: one step's kernel calls, recorded and priced as no-ops."""

import re
import sys

import numpy as np
import pytest
from numba.core.dispatcher import Dispatcher

from aecom_gym.studies import kernel_dispatch


@pytest.fixture(scope="module")
def measured():
    return kernel_dispatch.dispatch_cost("AeCoM/hover-bend-v0")


@pytest.fixture(scope="module")
def rows(measured):
    return measured[0]


def test_sets_the_dispatch_against_a_timed_step(measured):
    rows, step_us = measured
    # a control step is 20 physics substeps of ~10 us or more: the step outweighs its calls
    assert np.isfinite(step_us) and step_us > sum(k.dispatch_us for k in rows) > 0


def test_records_the_steps_kernel_calls_with_their_arguments(rows):
    by_name = {k.name: k for k in rows}
    # the sensor model's reading and the capstan refresh run once a control step at 50 Hz
    assert by_name["envs.sensing.read_worlds"].calls == 1
    assert by_name["envs.sensing.read_worlds"].arrays == by_name["envs.sensing.read_worlds"] \
        .arguments == 30
    assert by_name["friction.capstan_apply"].calls == 1
    assert all(0 < k.arrays <= k.arguments and k.dispatch_us > 0 for k in rows)
    assert [k.dispatch_us for k in rows] == sorted((k.dispatch_us for k in rows), reverse=True)


def test_puts_every_kernel_back_after_the_recorded_step(rows):
    from aecom_gym.envs import sensing
    from aecom_gym.friction import capstan_apply

    assert isinstance(sensing.read_worlds, Dispatcher)
    assert isinstance(capstan_apply, Dispatcher)
    stand_ins = [(name, attr) for name, module in list(sys.modules.items())
                 if name.startswith("aecom_gym") and module is not None
                 for attr, value in vars(module).items()
                 if getattr(value, "__qualname__", "").endswith("stand_in.<locals>.record")]
    assert stand_ins == []


def test_table_totals_are_the_rows_sums(rows, capsys):
    lines = kernel_dispatch.table(rows)
    total = lines[-1].strip("|").split("|")
    assert int(total[1]) == sum(k.calls for k in rows)
    assert int(total[3]) == sum(k.calls * k.arrays for k in rows)
    assert float(total[4]) == pytest.approx(sum(k.dispatch_us for k in rows), abs=0.01)
    assert len(lines) == len(rows) + 3
    kernel_dispatch.main(["AeCoM/circle-trace-v0"])
    out = capsys.readouterr().out
    assert "| envs.sensing.read_worlds | 1 | 30 | 30 |" in out
    assert np.isfinite(float(out.split("| total |")[1].splitlines()[0].split("|")[3]))
    assert re.search(r"dispatch: [0-9.]+ us of a [0-9]+ us env.step \([0-9.]+%\)", out)


def test_no_kernel_dispatched_is_an_error(monkeypatch):
    monkeypatch.setattr(kernel_dispatch, "_record_step", lambda env: {})
    with pytest.raises(RuntimeError, match="JIT disabled"):
        kernel_dispatch.dispatch_cost("AeCoM/hover-bend-v0")
