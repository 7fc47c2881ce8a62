"""tools/build_msgs.py: the rewrite of the wheels' CMake include paths and the built result."""

from __future__ import annotations

import importlib.util
import sys
import sysconfig
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope='module')
def build_msgs():
    path = REPO_ROOT / 'tools' / 'build_msgs.py'
    spec = importlib.util.spec_from_file_location('build_msgs', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FOREIGN_PY = '/opt/python/cp311-cp311/include/python3.11'
FOREIGN_NP = '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include'
EXPORT = (
    'set_target_properties(std_msgs::std_msgs__rosidl_generator_py PROPERTIES\n'
    '  INTERFACE_INCLUDE_DIRECTORIES "{py};{np}"\n'
    '  INTERFACE_LINK_LIBRARIES "std_msgs::std_msgs__rosidl_generator_c"\n'
    ')\n'
)


def test_rewrite_replaces_foreign_include_dirs(build_msgs, tmp_path):
    py_inc, np_inc = str(tmp_path / 'include' / 'python3.11'), str(tmp_path / 'np' / 'include')
    text = EXPORT.format(py=FOREIGN_PY, np=FOREIGN_NP)
    new = build_msgs.rewrite_include_paths(text, py_inc, np_inc)
    assert new == EXPORT.format(py=py_inc, np=np_inc)
    assert build_msgs.rewrite_include_paths(new, py_inc, np_inc) == new


def test_rewrite_keeps_existing_and_unrelated_paths(build_msgs, tmp_path):
    existing = tmp_path / 'other' / 'include' / 'python3.11'
    existing.mkdir(parents=True)
    text = ('INTERFACE_INCLUDE_DIRECTORIES "${_IMPORT_PREFIX}/include/std_msgs;'
            f'{existing};/usr/include/eigen3"\n')
    assert build_msgs.rewrite_include_paths(text, '/x/include/python3.11', '/x/np') == text


def test_rewrite_cmake_files_is_idempotent(build_msgs, tmp_path):
    cmake_dir = tmp_path / 'share' / 'std_msgs' / 'cmake'
    cmake_dir.mkdir(parents=True)
    export = cmake_dir / 'export_std_msgs__rosidl_generator_pyExport.cmake'
    export.write_text(EXPORT.format(py=FOREIGN_PY, np=FOREIGN_NP), encoding='utf-8')
    other = cmake_dir / 'std_msgsConfig.cmake'
    other.write_text('set(std_msgs_FOUND TRUE)\n', encoding='utf-8')

    changed = build_msgs.rewrite_cmake_files(tmp_path, '/here/include/python3.11', '/here/np')
    assert changed == [export]
    assert '/here/include/python3.11;/here/np' in export.read_text(encoding='utf-8')
    assert build_msgs.rewrite_cmake_files(tmp_path, '/here/include/python3.11', '/here/np') == []
    assert not list(cmake_dir.glob('*.tmp'))


def test_rewrite_cmake_files_names_a_missing_share(build_msgs, tmp_path):
    with pytest.raises(build_msgs.BuildError, match=str(tmp_path / 'share')):
        build_msgs.rewrite_cmake_files(tmp_path, '/a', '/b')


def test_venv_exports_hold_no_foreign_include_dirs(build_msgs):
    """After the build, the venv's CMake files name only this interpreter's include dirs."""
    import numpy

    prefix = Path(sys.prefix)
    if not (prefix / 'share' / 'std_msgs' / 'cmake').is_dir():
        pytest.skip('not a venv of ROS 2 wheels')
    py_inc, np_inc = sysconfig.get_paths()['include'], numpy.get_include()
    leftover = []
    for path in (prefix / 'share').rglob('*.cmake'):
        text = path.read_text(encoding='utf-8')
        if build_msgs.rewrite_include_paths(text, py_inc, np_inc) != text:
            leftover.append(path)
    assert leftover == []


def test_shoulder_msgs_installed_in_the_venv_prefix():
    """shoulder_msgs lives where the venv's start-up hook and sys.path already look."""
    import shoulder_msgs

    prefix = Path(sys.prefix)
    if not (prefix / 'share' / 'std_msgs' / 'cmake').is_dir():
        pytest.skip('not a venv of ROS 2 wheels')
    assert Path(shoulder_msgs.__file__).is_relative_to(prefix)
    assert (prefix / 'lib' / 'libshoulder_msgs__rosidl_typesupport_fastrtps_c.so').is_file()
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    assert (index / 'shoulder_msgs').is_file()
