"""Calibration of the synergy matrix from a session with phase markers (no rclpy).

Seed 001, sections 6.2.1-6.2.2: per DoF the user holds the positive extreme, then the
negative one (repeatedly), and rests. Envelope frames at rest give the threshold that
segments activity; the active frames of DoF i give Z_[i] = [W_i^p, W_i^n] C (eq. 6.3),
factorised by multilayer NMF (each layer factorises the previous layer's activations);
W = [W_1^p, W_1^n, ..., W_M^p, W_M^n] (eq. 6.2). tau scales c to 1 at the DoF extremes
(eq. 6.6); c_min and c_max are 0.1 and 0.9 of the calibration maximum (eq. 6.8).

Fewer DoFs, one direction: ``dof_directions`` says per DoF what the experiment records:
``both`` (the seed), ``positive`` or ``negative`` (one muscle, one direction: eq. 6.3 with a
single synergy, W_i^p or W_i^n alone, the other column and its tau zero, so c_i keeps the
sign of that direction) or ``none`` (the DoF is not calibrated: W's columns, tau, c_min and
c_max are zero and the decoder commands 0 on it). Only the phases of the recorded
directions are needed.

Bad channels (``channel_quality.assess_channels``) are excluded before the NMF and listed
with their cause in ``quality['bad_channels']``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sklearn.decomposition import NMF
from sklearn.exceptions import ConvergenceWarning

from emg_node.core.channel_quality import ChannelLimits, assess_channels
from emg_node.core.preprocessing import GridLayout, PreprocessingSettings

PHASE_REST = 'rest'
PHASE_DOF_POSITIVE = 'dof_positive'
PHASE_DOF_NEGATIVE = 'dof_negative'
#: What a DoF's calibration records (``dof_directions``).
DIRECTIONS = ('both', 'positive', 'negative', 'none')


class CalibrationError(ValueError):
    """A calibration session that cannot give a usable decoder; the message says what to do."""


@dataclass(frozen=True)
class CalibrationSettings:
    """How a session becomes a calibration (defaults from the seed where it gives them)."""

    dof_count: int = 2
    nmf_layers: int = 100                 # seed: Matlab nmf nested 100 times
    nmf_max_iter: int = 400
    nmf_seed: int = 0
    rest_threshold_sigma: float = 3.0     # activity threshold: rest mean + sigma * rest std
    min_active_fraction: float = 0.2      # of each hold's frames that must be above rest
    extreme_percentile: float = 95.0      # robust 'DoF extreme' for tau
    c_min_fraction: float = 0.1           # seed
    c_max_fraction: float = 0.9           # seed
    mean_frames: int = 4                  # 62.5 ms at one frame per 15.625 ms
    max_synergy_condition: float = 100.0  # above: W is treated as rank-deficient
    min_direction_selectivity: float = 2 / 3  # share of a synergy's activation in its own holds
    bad_channel_ratio: float = 2.0        # channel_quality.ChannelLimits
    bad_channel_robust_z: float = 3.5
    bad_channel_dead_ratio: float = 0.1
    bad_channel_line_fraction: float = 0.3
    bad_channel_spectrum_ratio: float = 1.3
    exclude_channels: tuple[int, ...] = ()
    dof_directions: tuple[str, ...] | None = None  # per DoF, DIRECTIONS; None: 'both' for every DoF

    def __post_init__(self) -> None:
        directions = ('both',) * self.dof_count if self.dof_directions is None else tuple(self.dof_directions)
        if len(directions) != self.dof_count or any(d not in DIRECTIONS for d in directions):
            raise ValueError(f'dof_directions {list(directions)} must give one of {list(DIRECTIONS)} '
                             f'for each of the {self.dof_count} DoFs')
        if all(d == 'none' for d in directions):
            raise ValueError("dof_directions are all 'none': calibrate at least one DoF")
        object.__setattr__(self, 'dof_directions', directions)
        object.__setattr__(self, 'exclude_channels', tuple(int(c) for c in self.exclude_channels))

    @property
    def channel_limits(self) -> ChannelLimits:
        return ChannelLimits(self.bad_channel_ratio, self.bad_channel_robust_z, self.bad_channel_dead_ratio,
                             self.bad_channel_line_fraction, self.bad_channel_spectrum_ratio)

    def used_columns(self) -> np.ndarray:
        """Per W column (2M: W_i^p, W_i^n per DoF): is that direction calibrated."""
        return np.array([[d in ('both', 'positive'), d in ('both', 'negative')]
                         for d in self.dof_directions]).reshape(-1)

    def phases(self) -> list[str]:
        """The phases a session of these directions needs, as 'phase index i' (rest first)."""
        pairs, names = self.used_columns().reshape(-1, 2), (PHASE_DOF_POSITIVE, PHASE_DOF_NEGATIVE)
        return [PHASE_REST] + [f'{phase} index {dof}' for dof, used in enumerate(pairs)
                               for phase, on in zip(names, used, strict=True) if on]

    def as_dict(self) -> dict[str, Any]:
        values = dict(self.__dict__)
        values['exclude_channels'] = list(self.exclude_channels)
        values['dof_directions'] = list(self.dof_directions)
        return values


@dataclass
class EmgCalibration:
    """Everything the online decoder needs, and what it was made from.

    Arrays: ``synergy_matrix`` W (``C x 2M``, unit columns, zero rows at excluded channels),
    ``rest_level`` (``C``, volts RMS), ``tau`` (``M x 2``: tau_i1, tau_i2), ``c_min``,
    ``c_max``, ``calibration_max`` (``M``), ``excluded`` and ``auto_excluded`` (``C`` bool).
    """

    layout: GridLayout
    preprocessing: PreprocessingSettings
    synergy_matrix: np.ndarray
    rest_level: np.ndarray
    activity_threshold: float
    tau: np.ndarray
    c_min: np.ndarray
    c_max: np.ndarray
    calibration_max: np.ndarray
    excluded: np.ndarray
    auto_excluded: np.ndarray
    mean_frames: int
    settings: CalibrationSettings = field(default_factory=CalibrationSettings)
    session_label: str = ''
    quality: dict[str, Any] = field(default_factory=dict)

    @property
    def excluded_channels(self) -> list[int]:
        return np.flatnonzero(self.excluded).tolist()

    @property
    def calibrated_dofs(self) -> np.ndarray:
        """Per DoF (M,): calibrated (``dof_directions`` not ``none``); the others command 0."""
        return np.array([direction != 'none' for direction in self.settings.dof_directions])

    def summary(self) -> dict[str, Any]:
        return {
            'session': self.session_label,
            'layout': self.layout.describe(),
            'excluded_channels': self.excluded_channels,
            'auto_excluded_channels': np.flatnonzero(self.auto_excluded).tolist(),
            'tau': np.round(self.tau, 6).tolist(),
            'c_min': np.round(self.c_min, 6).tolist(),
            'c_max': np.round(self.c_max, 6).tolist(),
            'activity_threshold_volts': float(self.activity_threshold),
            **self.quality,
        }


def label_frames(frame_stamps_ns: np.ndarray, segments: Sequence[Any]) -> tuple[np.ndarray, np.ndarray]:
    """Phase name (``''`` outside every segment) and index of each frame time.

    ``segments`` are ``srl_common.calibration_phases.Segment`` objects (closed intervals).
    """
    stamps = np.asarray(frame_stamps_ns, dtype=np.int64)
    phases = np.full(stamps.shape, '', dtype=object)
    indices = np.zeros(stamps.shape, dtype=np.int64)
    for segment in segments:
        inside = (stamps >= segment.begin_ns) & (stamps <= segment.end_ns)
        phases[inside] = segment.key.phase
        indices[inside] = segment.key.index
    return phases, indices


def nndsvda_init(matrix: np.ndarray, components: int, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """NNDSVDa initial factors (Boutsidis and Gallopoulos 2008), from an exact SVD.

    The same construction as scikit-learn's ``init='nndsvda'``, which computes a randomized
    SVD: for the small matrices of the nested layers that SVD costs more than the fit itself.
    """
    U, S, V = np.linalg.svd(matrix, full_matrices=False)
    basis = np.zeros((matrix.shape[0], components))
    coefficients = np.zeros((components, matrix.shape[1]))
    basis[:, 0] = np.sqrt(S[0]) * np.abs(U[:, 0])
    coefficients[0] = np.sqrt(S[0]) * np.abs(V[0])
    for j in range(1, components):
        x, y = U[:, j], V[j]
        parts = [(np.maximum(x, 0), np.maximum(y, 0)), (np.maximum(-x, 0), np.maximum(-y, 0))]
        norms = [(np.linalg.norm(u), np.linalg.norm(v)) for u, v in parts]
        side = 0 if norms[0][0] * norms[0][1] > norms[1][0] * norms[1][1] else 1
        (u, v), (u_norm, v_norm) = parts[side], norms[side]
        scale = np.sqrt(S[j] * u_norm * v_norm)
        basis[:, j] = scale * u / u_norm
        coefficients[j] = scale * v / v_norm
    for factor in (basis, coefficients):
        # NNDSVDa: near-zero entries become the data mean, so no entry starts stuck at 0.
        factor[(factor < eps) | (factor == 0)] = matrix.mean()
    return basis, coefficients


def multilayer_nmf(data: np.ndarray, components: int, layers: int, *, seed: int = 0,
                   max_iter: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Multilayer NMF: ``data`` (``N x T``, non-negative) ~ W1 W2 ... WL H_L.

    Layer 1 factorises ``data`` = W1 H1; layer l factorises H_{l-1} = W_l H_l. Returns the
    product W (``N x components``) and H_L (``components x T``). scikit-learn's coordinate
    descent NMF, every layer started from NNDSVDa (scikit-learn's for layer 1, the exact-SVD
    ``nndsvda_init`` for the nested layers): deterministic.
    """
    def factorise(matrix: np.ndarray, nested: bool) -> tuple[np.ndarray, np.ndarray]:
        model = NMF(n_components=components, init='custom' if nested else 'nndsvda',
                    max_iter=max_iter, random_state=seed)
        start = nndsvda_init(matrix, components) if nested else (None, None)
        with warnings.catch_warnings():
            # A layer that stops at max_iter is still a valid non-negative factorisation.
            warnings.simplefilter('ignore', ConvergenceWarning)
            basis = model.fit_transform(matrix, W=start[0], H=start[1])
        return basis, model.components_

    synergies, activations = factorise(data, nested=False)
    for _ in range(layers - 1):
        mixing, activations = factorise(activations, nested=True)
        synergies = synergies @ mixing
    return synergies, activations


def _moving_mean(values: np.ndarray, frames: int) -> np.ndarray:
    """Causal mean over the last ``frames`` rows (fewer at the start), as the decoder does."""
    cumulative = np.cumsum(np.vstack([np.zeros(values.shape[1]), values]), axis=0)
    rows = np.arange(1, values.shape[0] + 1)
    lower = np.maximum(rows - frames, 0)
    return (cumulative[rows] - cumulative[lower]) / (rows - lower)[:, None]


def _check_phases(phases: np.ndarray, indices: np.ndarray, settings: CalibrationSettings) -> None:
    present = {PHASE_REST} if (phases == PHASE_REST).any() else set()
    for dof in range(settings.dof_count):
        for phase in (PHASE_DOF_POSITIVE, PHASE_DOF_NEGATIVE):
            if ((phases == phase) & (indices == dof)).any():
                present.add(f'{phase} index {dof}')
    missing = [phase for phase in settings.phases() if phase not in present]
    if missing:
        raise CalibrationError(
            f'calibration session lacks the phases {missing}: record every calibrated DoF holding its '
            'extremes (CalibrationPhase markers with index = DoF, from 0) and a rest phase, then compute '
            f'again; or, if the experiment has fewer DoFs or one direction, set dof_directions '
            f'(now {list(settings.dof_directions)}; e.g. [positive, none] for one muscle)')


def _split_directions(synergies: np.ndarray, activations: np.ndarray, positive: np.ndarray,
                      dof: int, min_selectivity: float) -> tuple[np.ndarray, np.ndarray]:
    """Order the two NMF components as (W^p, W^n) by where each is active.

    Each component must carry at least ``min_selectivity`` of its mean activation in its own
    direction's holds, or the two directions are not separable.
    """
    mean_positive = activations[:, positive].mean(axis=1)
    mean_negative = activations[:, ~positive].mean(axis=1)
    share_positive = mean_positive / (mean_positive + mean_negative + 1e-300)
    p = int(np.argmax(share_positive))
    n = 1 - p
    if min(share_positive[p], 1.0 - share_positive[n]) < min_selectivity:
        raise CalibrationError(
            f'DoF {dof}: the positive and negative holds activate the same synergy, so the two '
            'directions cannot be told apart: check that the holds were done in opposite '
            'directions (and the markers match them), then record the DoF again; if the muscles '
            'under the grids drive only one direction, set that DoF\'s dof_directions to it')
    pair = synergies[:, [p, n]]
    norms = np.linalg.norm(pair, axis=0)
    if not (norms > 0).all():
        raise CalibrationError(f'DoF {dof}: a synergy is all zero: record the DoF again')
    return pair / norms, activations[[p, n]]


def calibrate(frames: np.ndarray, phases: np.ndarray, indices: np.ndarray, layout: GridLayout,
              preprocessing: PreprocessingSettings, settings: CalibrationSettings | None = None,
              session_label: str = '',
              spectra: tuple[np.ndarray, np.ndarray] | None = None) -> EmgCalibration:
    """Compute a calibration from envelope ``frames`` (``T x C``) labelled per frame.

    ``phases``/``indices`` label each frame (``label_frames``); ``spectra`` (the session's
    ``ChannelSpectra.psd()``, optional) lets bad-channel detection find line noise and tell
    gain faults from noise. Raises ``CalibrationError`` for missing phases, too little
    activity above rest, too few usable channels, synergies that cannot be separated, or a
    rank-deficient W.
    """
    settings = settings or CalibrationSettings()
    frames = np.asarray(frames, dtype=float)
    phases, indices = np.asarray(phases, dtype=object), np.asarray(indices)
    if frames.ndim != 2 or frames.shape[1] != layout.channels or frames.shape[0] != phases.size:
        raise CalibrationError(f'{frames.shape} envelope frames with {phases.size} labels do not '
                               f'fit {layout.describe()}')
    if not np.isfinite(frames).all():
        raise CalibrationError('calibration frames contain NaN or infinity: record the session again')
    _check_phases(phases, indices, settings)
    dof_count, directions = settings.dof_count, settings.dof_directions

    assessment = assess_channels(np.median(frames, axis=0), layout, settings.channel_limits, spectra,
                                 (preprocessing.band_low_hz, preprocessing.band_high_hz))
    auto_excluded = assessment.bad
    excluded = auto_excluded.copy()
    explicit = np.asarray(settings.exclude_channels, dtype=int)
    if explicit.size and ((explicit < 0) | (explicit >= layout.channels)).any():
        raise CalibrationError(f'exclude_channels {explicit.tolist()} has channels outside '
                               f'0..{layout.channels - 1}: fix the exclude_channels parameter')
    excluded[explicit] = True
    included = ~excluded
    used = settings.used_columns()
    if included.sum() < used.sum():
        raise CalibrationError(
            f'only {int(included.sum())} of {layout.channels} channels are usable '
            f'({int(auto_excluded.sum())} flagged bad): check the grids and their contact')

    rest = phases == PHASE_REST
    rest_level = frames[rest].mean(axis=0)
    activity = (frames[:, included] - rest_level[included]).mean(axis=1)
    rest_activity = activity[rest]
    threshold = float(rest_activity.mean() + settings.rest_threshold_sigma * rest_activity.std())
    active = activity > threshold
    excess = np.maximum(frames - rest_level, 0.0)
    excess[:, excluded] = 0.0

    columns, masks = [], []
    quality: dict[str, Any] = {'active_frames': {}, 'dof_directions': list(directions),
                               'bad_channels': [f.as_dict(layout) for f in assessment.faults],
                               'grid_warnings': assessment.grid_warnings}
    for dof, direction in enumerate(directions):
        holds = {name: (phases == phase) & (indices == dof) & (direction in ('both', name))
                 for name, phase in (('positive', PHASE_DOF_POSITIVE), ('negative', PHASE_DOF_NEGATIVE))}
        pair = np.zeros((int(included.sum()), 2))
        masks.append((holds['positive'] & active, holds['negative'] & active))
        if direction == 'none':
            columns.append(pair)
            continue
        for name, mask in holds.items():
            if not mask.any():
                continue
            fraction = (mask & active).sum() / mask.sum()
            quality['active_frames'][f'dof{dof}_{name}'] = int((mask & active).sum())
            if fraction < settings.min_active_fraction:
                raise CalibrationError(
                    f'DoF {dof} {name}: only {fraction:.0%} of the hold is above the rest level '
                    f'(need {settings.min_active_fraction:.0%}): hold the extreme more strongly, '
                    'check electrode contact and that the rest phase was relaxed, then record again')
        selected = (holds['positive'] | holds['negative']) & active
        data = excess[selected][:, included].T
        if direction == 'both':
            synergies, activations = multilayer_nmf(data, 2, settings.nmf_layers, seed=settings.nmf_seed,
                                                    max_iter=settings.nmf_max_iter)
            pair, _ = _split_directions(synergies, activations, holds['positive'][selected], dof,
                                        settings.min_direction_selectivity)
        else:
            # One direction (eq. 6.3 with one synergy): a one-component multilayer NMF.
            synergy, _ = multilayer_nmf(data, 1, settings.nmf_layers, seed=settings.nmf_seed,
                                        max_iter=settings.nmf_max_iter)
            norm = np.linalg.norm(synergy[:, 0])
            if not norm > 0:
                raise CalibrationError(f'DoF {dof}: the synergy is all zero: record the DoF again')
            pair[:, 0 if direction == 'positive' else 1] = synergy[:, 0] / norm
        columns.append(pair)

    W_included = np.hstack(columns)
    W_used = W_included[:, used]
    singular = np.linalg.svd(W_used, compute_uv=False)
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else np.inf
    if condition > settings.max_synergy_condition:
        raise CalibrationError(
            f'the synergy matrix is rank-deficient (condition number {condition:.3g} > '
            f'{settings.max_synergy_condition:g}): two DoFs use the same muscles; place the grids '
            'over the muscles of each DoF, or choose DoFs driven by different muscles, and recalibrate')
    quality['synergy_condition'] = round(condition, 3)
    W = np.zeros((layout.channels, 2 * dof_count))
    W[included] = W_included

    components = np.zeros((frames.shape[0], 2 * dof_count))
    components[:, used] = excess[:, included] @ np.linalg.pinv(W_used).T
    tau = np.zeros((dof_count, 2))
    for dof, (positive, negative) in enumerate(masks):
        for side, mask in enumerate((positive, negative)):
            if not used[2 * dof + side]:
                continue
            extreme = np.percentile(components[mask, 2 * dof + side], settings.extreme_percentile)
            if extreme <= 0:
                raise CalibrationError(f'DoF {dof}: the decoded activation at the extremes is not positive: '
                                       'record the DoF again with clear holds')
            tau[dof, side] = 1.0 / extreme
    control = tau[:, 0] * components[:, 0::2] - tau[:, 1] * components[:, 1::2]
    control_mean = _moving_mean(control, settings.mean_frames)
    holds = (phases == PHASE_DOF_POSITIVE) | (phases == PHASE_DOF_NEGATIVE)
    calibration_max = np.array([
        np.abs(control_mean[holds & (indices == dof), dof]).max() if directions[dof] != 'none' else 0.0
        for dof in range(dof_count)])
    return EmgCalibration(
        layout=layout, preprocessing=preprocessing, synergy_matrix=W, rest_level=rest_level,
        activity_threshold=threshold, tau=tau, c_min=settings.c_min_fraction * calibration_max,
        c_max=settings.c_max_fraction * calibration_max, calibration_max=calibration_max,
        excluded=excluded, auto_excluded=auto_excluded, mean_frames=settings.mean_frames,
        settings=settings, session_label=session_label, quality=quality)
