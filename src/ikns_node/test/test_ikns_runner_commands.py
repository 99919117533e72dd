"""The runner's commands, built from the mapping's tuples at once, against
``CommandOutput.make`` with the same arguments (the construction they replaced): equal in every
field, types included, for each output mapping, valid values, holds and a non-finite control."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ikns_node.core.mappings import MAPPINGS
from ikns_node.core.runner import IknsRunner
from ikns_node.parameters import parameter_specs
from srl_common.commands import CommandOutput
from srl_common.parameters import resolve_parameters


def _fields(command):
    return [(f.name, type(v).__name__, v.dtype.str if isinstance(v, np.ndarray) else None,
             v.tolist() if isinstance(v, np.ndarray) else v)
            for f in dataclasses.fields(command) for v in [getattr(command, f.name)]]


@pytest.mark.parametrize('mapping', MAPPINGS)
def test_commands_equal_command_output_make(mapping):
    params = resolve_parameters(parameter_specs('ikns'), 'ikns_node', (), {'output_mapping': mapping})
    runner = IknsRunner(params)
    m = runner.mapping
    for stamp, control in ((0, 0.0), (10**18 + 7, 0.25), (5, 1.0), (6, None), (7, float('nan')), (8, 0.999)):
        valid = control is not None and np.isfinite(control)
        value = m.value(control) if valid else m.hold_value()
        expected = CommandOutput.make(stamp, 'ikns', [m.dof_name], [m.mode], [value], valid)
        assert _fields(runner.command(stamp, control)) == _fields(expected)
