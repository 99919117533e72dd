"""The four calibration services every calibrating node offers, written once, and what a node
says when its calibration file keeps it from configuring.

``~/start_calibration``, ``~/stop_calibration``, ``~/compute_calibration`` and
``~/load_calibration`` (srl_interfaces/srv) call a ``CalibrationHandler``; summaries are
YAML, a refusal is ``success = false`` with a message that says what to do, and a handler
that raises ``ValueError`` (a bad file, a refused calibration) is answered, never crashes
the node. ``configure_failure_diagnostics`` keeps an unconfigured node's reason (the file
and what is wrong with it) on ``/diagnostics`` until the next configure.
"""

from __future__ import annotations

from typing import Any, Protocol

import yaml

from srl_common.diagnostics import ERROR, DiagnosticsReporter
from srl_interfaces.srv import ComputeCalibration, LoadCalibration, StartCalibration, StopCalibration


class CalibrationHandler(Protocol):
    """What a node does for each service; summaries are plain dicts (dumped as YAML)."""

    def start_calibration(self, session_label: str) -> tuple[str, dict[str, Any]]: ...

    def stop_calibration(self) -> tuple[str, dict[str, Any]]: ...

    def compute_calibration(self, output_path: str) -> tuple[str, dict[str, Any], str]:
        """(message, summary, path written or ''); raise ``ValueError`` to refuse."""

    def load_calibration(self, path: str) -> tuple[str, dict[str, Any]]:
        """(message, summary); raise ``ValueError`` (or a subclass) to refuse."""


def _yaml(summary: dict[str, Any]) -> str:
    return yaml.safe_dump(summary, sort_keys=False) if summary else ''


def create_calibration_services(node: Any, handler: CalibrationHandler) -> list[Any]:
    """Create the four services on ``node``; returns them (for ``ManagedNode.own``)."""

    def start(request: StartCalibration.Request, response: StartCalibration.Response):
        response.message, summary = handler.start_calibration(request.session_label)
        response.success, response.summary = True, _yaml(summary)
        return response

    def stop(request: StopCalibration.Request, response: StopCalibration.Response):
        response.message, summary = handler.stop_calibration()
        response.success, response.summary = True, _yaml(summary)
        return response

    def compute(request: ComputeCalibration.Request, response: ComputeCalibration.Response):
        try:
            response.message, summary, response.calibration_path = handler.compute_calibration(
                request.output_path)
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        response.success, response.summary = True, _yaml(summary)
        return response

    def load(request: LoadCalibration.Request, response: LoadCalibration.Response):
        try:
            response.message, summary = handler.load_calibration(request.path)
        except (ValueError, OSError) as error:
            response.success, response.message = False, str(error)
            return response
        response.success, response.summary = True, _yaml(summary)
        return response

    return [node.create_service(StartCalibration, '~/start_calibration', start),
            node.create_service(StopCalibration, '~/stop_calibration', stop),
            node.create_service(ComputeCalibration, '~/compute_calibration', compute),
            node.create_service(LoadCalibration, '~/load_calibration', load)]


def configure_failure_diagnostics(node: Any, parameter: str, path: str, error: Exception,
                                  hardware_id: str = '') -> DiagnosticsReporter:
    """A reporter saying on ``/diagnostics`` that configure failed on calibration file ``path``.

    The node released what configure made and stays unconfigured; without this its status
    would be silent (or read "no calibration loaded") although a file was given. The reporter
    publishes at once and then every second: ERROR "not configured: ..." with ``parameter``
    = ``path`` among its values. The node destroys it when it configures again.
    """
    reporter = DiagnosticsReporter(node, hardware_id)
    reporter.set_summary(ERROR, f'not configured: {parameter} {path} cannot be used: {error}')
    reporter.set_value(parameter, path)
    reporter.set_value('configured', False)
    reporter.publish()
    return reporter
