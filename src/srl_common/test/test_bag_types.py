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


def test_each_typestore_is_its_own_and_an_edited_definition_is_read_again(tmp_path):
    """The parsed definitions are cached per file version; the typestores built from them are not
    shared (a caller may register types of its own) and follow an edited .msg file."""
    import os
    import shutil

    from rosbags.typesys import get_types_from_msg

    for path in interface_msg_dir().glob('*.msg'):
        shutil.copy(path, tmp_path / path.name)
    first, second = srl_typestore(tmp_path), srl_typestore(tmp_path)
    first.register(get_types_from_msg('float64 level', 'foreign_pkg/msg/Level'))
    assert 'foreign_pkg/msg/Level' in first.fielddefs
    assert 'foreign_pkg/msg/Level' not in second.fielddefs
    command = 'srl_interfaces/msg/SrlCommand'
    assert first.fielddefs[command] == second.fielddefs[command]

    edited = tmp_path / 'SampleBlock.msg'
    edited.write_text(edited.read_text() + '\nfloat64 added_field_for_the_test\n')
    stat = edited.stat()
    os.utime(edited, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000_000))  # a later version
    fields = [name for name, _ in srl_typestore(tmp_path).fielddefs['srl_interfaces/msg/SampleBlock'][1]]
    assert fields[-1] == 'added_field_for_the_test'
