"""srl_common.bag_types: locating the .msg files and the typestore they make."""

import pytest

from srl_common.bag_types import MSG_DIR_ENV, TypesNotFound, interface_msg_dir, srl_typestore


def test_installed_definitions_are_found_and_registered():
    directory = interface_msg_dir()
    assert (directory / 'SrlCommand.msg').is_file()
    store = srl_typestore()
    assert 'srl_interfaces/msg/GazeTargetArray' in store.fielddefs
    assert store.types['srl_interfaces/msg/SrlCommand'].MODE_VELOCITY == 1


def test_an_empty_definition_directory_is_refused_clearly(tmp_path, monkeypatch):
    monkeypatch.setenv(MSG_DIR_ENV, str(tmp_path))
    with pytest.raises(TypesNotFound, match=r'no \.msg files in'):
        srl_typestore()
