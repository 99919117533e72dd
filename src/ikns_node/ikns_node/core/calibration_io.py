"""IKNS and EKNS calibration files (versioned .npz via srl_common.calibration_files).

Schema ``ikns`` version 1: header metadata ``joint_names``, ``arm_parameters`` (segment
lengths, m), ``rho`` (m), ``source`` (recording or session label), ``settings`` (the
calibration's tunables) and ``created``; arrays ``centroids`` (N, 3) m,
``null_space_direction`` (N, J), ``minimum`` (N,) and ``maximum`` (N,) rad,
``explained_variance`` (N,), ``sample_count`` (N,).
Schema ``ekns`` version 1: metadata ``joint_name``, ``source``; arrays ``maxima`` (R,) rad
and ``mean_maximum`` () rad.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ikns_node.core.calibration import IknsCalibration
from ikns_node.core.ekns import EknsCalibration
from srl_common.calibration_files import CalibrationFileError, load_calibration, save_calibration

IKNS_SCHEMA, IKNS_VERSION = 'ikns', 1
EKNS_SCHEMA, EKNS_VERSION = 'ekns', 1
#: The least range M_j - m_j of a usable cluster (rad): real null-space exploration spans tenths of
#: a radian; below this eq. 2 divides by (almost) zero.
MIN_RANGE_RAD = 1e-6
_IKNS_ARRAYS = ('centroids', 'null_space_direction', 'minimum', 'maximum', 'explained_variance',
                'sample_count')


def save_ikns(path: Path | str, calibration: IknsCalibration) -> Path:
    metadata = {'joint_names': list(calibration.joint_names), 'arm_parameters': calibration.arm_parameters,
                'rho': calibration.rho, 'source': calibration.source,
                'settings': calibration.settings}
    arrays = {name: getattr(calibration, name) for name in _IKNS_ARRAYS}
    return save_calibration(path, IKNS_SCHEMA, IKNS_VERSION, metadata, arrays)


def load_ikns(path: Path | str, joint_names: Sequence[str] | None = None) -> IknsCalibration:
    """Load an ``ikns`` file; with ``joint_names``, refuse a file made for another joint set."""
    loaded = load_calibration(path, IKNS_SCHEMA, IKNS_VERSION)
    missing = [name for name in _IKNS_ARRAYS if name not in loaded.arrays]
    names = tuple(loaded.metadata.get('joint_names', ()))
    if missing or not names:
        raise CalibrationFileError(
            f'calibration file {path} lacks {missing or ["joint_names"]}: re-run the calibration')
    if joint_names is not None and tuple(joint_names) != names:
        raise CalibrationFileError(
            f'calibration file {path} was made for joints {list(names)}, this node decodes '
            f'{list(joint_names)}: re-run the calibration, or set joint_names to the file\'s joints')
    arrays = loaded.arrays
    n = len(arrays['centroids'])
    shapes_ok = (arrays['centroids'].shape == (n, 3)
                 and arrays['null_space_direction'].shape == (n, len(names))
                 and all(arrays[k].shape == (n,) for k in _IKNS_ARRAYS[2:]))
    if not shapes_ok or not all(np.isfinite(arrays[k]).all() for k in _IKNS_ARRAYS):
        raise CalibrationFileError(
            f'calibration file {path} has inconsistent or non-finite arrays: re-run the calibration')
    span = arrays['maximum'] - arrays['minimum']
    flat = np.flatnonzero(~(span > MIN_RANGE_RAD))
    if flat.size:
        j = int(flat[0])
        raise CalibrationFileError(
            f'calibration file {path}: cluster {j} has a zero or negative range (M_j - m_j = {span[j]:.3g} '
            f'rad; clusters {flat.tolist()}): eq. 2 divides by M_j - m_j, so the command would not follow '
            'the null space there: re-run the calibration, exploring the null space at every point')
    return IknsCalibration(
        joint_names=names, centroids=arrays['centroids'], null_space_direction=arrays['null_space_direction'],
        minimum=arrays['minimum'], maximum=arrays['maximum'],
        explained_variance=arrays['explained_variance'], sample_count=arrays['sample_count'],
        rho=float(loaded.metadata.get('rho', 0.0)),
        arm_parameters=dict(loaded.metadata.get('arm_parameters', {})),
        source=str(loaded.metadata.get('source', '')),
        settings=dict(loaded.metadata.get('settings', {})))


def save_ekns(path: Path | str, calibration: EknsCalibration) -> Path:
    return save_calibration(path, EKNS_SCHEMA, EKNS_VERSION,
                            {'joint_name': calibration.joint_name, 'source': calibration.source},
                            {'maxima': calibration.maxima,
                             'mean_maximum': np.array(calibration.mean_maximum)})


def load_ekns(path: Path | str, joint_name: str | None = None) -> EknsCalibration:
    loaded = load_calibration(path, EKNS_SCHEMA, EKNS_VERSION)
    name = str(loaded.metadata.get('joint_name', ''))
    if joint_name is not None and name != joint_name:
        raise CalibrationFileError(
            f'calibration file {path} was made for foot joint {name!r}, this node reads '
            f'{joint_name!r}: re-run the EKNS calibration or set foot_joint')
    try:
        mean_maximum = float(loaded.arrays['mean_maximum'])
        maxima = loaded.arrays['maxima']
    except KeyError:
        raise CalibrationFileError(f'calibration file {path} lacks EKNS arrays: re-run it') from None
    if not (np.isfinite(mean_maximum) and mean_maximum > 0):
        raise CalibrationFileError(f'calibration file {path}: theta-hat {mean_maximum} is not positive')
    return EknsCalibration(mean_maximum, maxima, name, str(loaded.metadata.get('source', '')))
