"""DeferredMain: a Ctrl-C while a node module imports ends the executable with exit 0."""

import os
import signal
import sys
import time

import pytest

from srl_common.entry import DeferredMain

SLOW_MODULE = '''
import os, signal
os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C arrives while the heavy imports run
STARTED = []
def main():
    STARTED.append(True)
    return 0
'''

QUIET_MODULE = '''
STARTED = []
def main():
    STARTED.append(True)
    return 'ran'
class Node: pass
main.node_factory = Node
'''


@pytest.fixture
def module_dir(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ('slow_node_module', 'quiet_node_module'):
        sys.modules.pop(name, None)


def test_a_sigint_during_the_import_exits_0_without_starting_the_node(module_dir):
    (module_dir / 'slow_node_module.py').write_text(SLOW_MODULE)
    with pytest.raises(SystemExit) as stopped:
        DeferredMain('slow_node_module')()
    assert stopped.value.code == 0
    assert sys.modules['slow_node_module'].STARTED == []
    # The default handler is back: a later Ctrl-C raises KeyboardInterrupt as usual.
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the handler runs at the next bytecode: at once


def test_without_a_sigint_main_runs_and_the_node_factory_is_reachable(module_dir):
    (module_dir / 'quiet_node_module.py').write_text(QUIET_MODULE)
    entry = DeferredMain('quiet_node_module')
    assert entry() == 'ran'
    assert entry.node_factory is sys.modules['quiet_node_module'].Node
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.parametrize('delay_s', [0.0, 0.4, 1.5, 3.0])
def test_ctrl_c_in_the_first_seconds_of_a_node_executable_exits_0(delay_s, tmp_path):
    from srl_common.processes import NodeProcess, executable_path

    # emg_node imports the most (scikit-learn, SciPy): the SIGINT lands in its imports, in
    # rclpy.init or node creation, or in spin, depending on the delay and the machine's load.
    # The delay counts from the executable's announcement that DeferredMain handles SIGINT:
    # before it, Python itself is starting and no program can handle one (NodeProcess counts
    # such a stop as clean; here the SIGINT must be the executable's to handle).
    process = NodeProcess([str(executable_path('emg_node', 'emg_node'))], tmp_path)
    deadline = time.monotonic() + 60.0
    while not process.handles_sigint:
        assert time.monotonic() < deadline and process.running(), process.output()
        time.sleep(0.01)
    time.sleep(delay_s)
    assert process.stop(60) == 0, process.output()
    assert not process.interrupted_while_starting
    assert 'Traceback' not in process.output()
