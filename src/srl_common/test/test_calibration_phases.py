"""srl_common.calibration_phases: markers of one HMI become labelled segments."""

import pytest

from srl_common.calibration_phases import PhaseError, PhaseKey, PhaseSegments
from srl_interfaces.msg import CalibrationPhase


def marker(event, phase='point', index=0, repetition=0, hmi='ikns'):
    return CalibrationPhase(hmi=hmi, phase=phase, index=index, repetition=repetition, event=event)


def test_segments_and_labels():
    segments = PhaseSegments('ikns')
    assert segments.add_marker(marker(CalibrationPhase.EVENT_BEGIN, index=3), 100) is None
    assert segments.phase_at(150) == PhaseKey('point', 3, 0)
    closed = segments.add_marker(marker(CalibrationPhase.EVENT_END, index=3), 200)
    assert (closed.begin_ns, closed.end_ns) == (100, 200)
    assert segments.phase_at(250) is None and segments.phase_at(200) == PhaseKey('point', 3)
    assert segments.add_marker(marker(CalibrationPhase.EVENT_BEGIN, hmi='emg'), 300) is None
    assert segments.open_phase is None and segments.phases() == {'point'}


def test_inconsistent_markers_are_refused():
    segments = PhaseSegments('emg')
    with pytest.raises(PhaseError, match='ends but None is open'):
        segments.add_marker(marker(CalibrationPhase.EVENT_END, 'rest', hmi='emg'), 10)
    segments.add_marker(marker(CalibrationPhase.EVENT_BEGIN, 'rest', hmi='emg'), 10)
    with pytest.raises(PhaseError, match='begins while'):
        segments.add_marker(marker(CalibrationPhase.EVENT_BEGIN, 'dof_positive', hmi='emg'), 20)
