"""The launch file compiles, names executables that exist and a parameters file that exists.

ros2 launch has no wheel on PyPI, so the file cannot run here: it is checked statically (its
syntax tree) against setup.py, the installed console scripts and the config folder.
"""

from __future__ import annotations

import ast
import py_compile
from importlib import metadata
from pathlib import Path

import pytest

from shoulder_ros.node.params import node_parameters_from_file
from shoulder_ros.node.stability_node import JOINT_STATES_TOPIC

REPO = Path(__file__).resolve().parent.parent
LAUNCH_FILES = sorted((REPO / 'launch').glob('*.launch.py'))


def _console_scripts_of_setup_py() -> dict[str, str]:
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    entries = [ast.literal_eval(e) for e in value.elts]
                    return dict(tuple(part.strip() for part in e.split('=', 1)) for e in entries)
    raise AssertionError('no console_scripts in setup.py')


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', None) == name]


def _kw(call, name):
    for k in call.keywords:
        if k.arg == name:
            return k.value
    return None


def test_there_is_a_launch_file_and_no_placeholder():
    assert [p.name for p in LAUNCH_FILES] == ['stability.launch.py']
    assert not (REPO / 'launch' / '.gitkeep').exists()


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_compiles_and_defines_the_entry_point(path, tmp_path):
    py_compile.compile(str(path), cfile=str(tmp_path / 'launch.pyc'), doraise=True)
    tree = ast.parse(path.read_text())
    functions = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert 'generate_launch_description' in functions
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert modules <= {'launch', 'launch.actions', 'launch.conditions', 'launch.substitutions',
                       'launch_ros.actions', 'launch_ros.parameter_descriptions', 'launch_ros.substitutions'}


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_names_existing_executables_and_files(path):
    tree = ast.parse(path.read_text())
    setup_scripts = _console_scripts_of_setup_py()
    installed = {ep.name: ep.value for ep in metadata.entry_points(group='console_scripts')
                 if ep.dist is not None and ep.dist.name.replace('-', '_') == 'shoulder_ros'}
    nodes = _calls(tree, 'Node')
    assert nodes
    executables = set()
    for call in nodes:
        assert ast.literal_eval(_kw(call, 'package')) == 'shoulder_ros'
        exe = ast.literal_eval(_kw(call, 'executable'))
        executables.add(exe)
        assert exe in setup_scripts and installed.get(exe) == setup_scripts[exe]
        module = setup_scripts[exe].split(':')[0]
        assert (REPO / (module.replace('.', '/') + '.py')).is_file()
        # the remapped input is the topic the node subscribes
        remaps = ast.literal_eval(_kw(call, 'remappings').elts[0].elts[0])
        assert remaps == JOINT_STATES_TOPIC
    assert 'stability_node' in executables
    # the parameters file: PathJoinSubstitution([FindPackageShare('shoulder_ros'), 'config', <file>])
    (joined,) = _calls(tree, 'PathJoinSubstitution')
    share, *parts = joined.args[0].elts
    assert ast.literal_eval(share.args[0]) == 'shoulder_ros'
    rel = Path(*[ast.literal_eval(p) for p in parts])
    assert (REPO / rel).is_file()
    assert node_parameters_from_file(REPO / rel)  # a parameters file for the node
    # installed into share/shoulder_ros/config and share/shoulder_ros/launch by setup.py
    setup_text = (REPO / 'setup.py').read_text()
    assert "glob('config/*.yaml')" in setup_text and "glob('launch/*.py')" in setup_text


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_every_launch_configuration_is_declared(path):
    tree = ast.parse(path.read_text())
    declared = {ast.literal_eval(c.args[0]) for c in _calls(tree, 'DeclareLaunchArgument')}
    used = {ast.literal_eval(c.args[0]) for c in _calls(tree, 'LaunchConfiguration')}
    assert used and used <= declared, used - declared
    for call in _calls(tree, 'DeclareLaunchArgument'):
        assert _kw(call, 'default_value') is not None and _kw(call, 'description') is not None
