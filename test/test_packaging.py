"""The package is a correct ament_python package and a light import."""

from __future__ import annotations

import configparser
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import pytest

from ros_support import child_env

REPO_ROOT = Path(__file__).resolve().parent.parent

EXEC_DEPENDS = {
    'rclpy', 'std_msgs', 'sensor_msgs', 'geometry_msgs', 'visualization_msgs', 'diagnostic_msgs',
    'std_srvs', 'rosgraph_msgs', 'shoulder_msgs', 'python3-numpy', 'python3-numba', 'python3-scipy',
    'python3-yaml', 'python3-matplotlib', 'python3-tqdm', 'launch', 'launch_ros', 'ros2launch',
}
CONSOLE_SCRIPTS = {
    'shoulder-stability': 'shoulder_ros.cli:main',
    'stability_node': 'shoulder_ros.node.stability_node:main',
    'motion_source': 'shoulder_ros.node.motion_source:main',
}


def _texts(root: ET.Element, tag: str) -> set[str]:
    return {(element.text or '').strip() for element in root.findall(tag)}


def test_setup_cfg_puts_scripts_where_ros2_run_looks():
    config = configparser.ConfigParser(interpolation=None)
    config.read(REPO_ROOT / 'setup.cfg', encoding='utf-8')
    assert config.get('develop', 'script_dir') == '$base/lib/shoulder_ros'
    assert config.get('install', 'install_scripts') == '$base/lib/shoulder_ros'


def test_package_xml():
    root = ET.parse(REPO_ROOT / 'package.xml').getroot()
    assert root.tag == 'package'
    assert root.get('format') == '3'
    assert root.findtext('name') == 'shoulder_ros'
    assert root.findtext('version') == '0.1.0'
    assert root.findtext('license') == 'Apache-2.0'
    assert (root.findtext('description') or '').strip()
    assert root.find('maintainer').get('email')
    assert _texts(root, 'exec_depend') == EXEC_DEPENDS
    assert _texts(root, 'test_depend') == {'python3-pytest'}
    assert root.findtext('export/build_type') == 'ament_python'


def test_interface_package_xml_and_cmake():
    root = ET.parse(REPO_ROOT / 'msg_defs' / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == 'shoulder_msgs'
    assert 'rosidl_default_generators' in _texts(root, 'buildtool_depend')
    assert {'std_msgs', 'geometry_msgs'} <= _texts(root, 'depend')
    assert 'rosidl_default_runtime' in _texts(root, 'exec_depend')
    assert _texts(root, 'member_of_group') == {'rosidl_interface_packages'}
    assert root.findtext('export/build_type') == 'ament_cmake'
    cmake = (REPO_ROOT / 'msg_defs' / 'CMakeLists.txt').read_text(encoding='utf-8')
    assert 'project(shoulder_msgs)' in cmake
    assert 'rosidl_generate_interfaces' in cmake
    for msg in sorted((REPO_ROOT / 'msg_defs' / 'msg').glob('*.msg')):
        assert f'"msg/{msg.name}"' in cmake


def test_resource_marker():
    marker = REPO_ROOT / 'resource' / 'shoulder_ros'
    assert marker.is_file()
    assert marker.stat().st_size == 0


def test_versions_agree():
    import shoulder_ros

    root = ET.parse(REPO_ROOT / 'package.xml').getroot()
    assert shoulder_ros.__version__ == root.findtext('version') == metadata.version('shoulder_ros')


def test_console_scripts_declared():
    scripts = {ep.name: ep.value for ep in metadata.entry_points(group='console_scripts')
               if ep.dist is not None and ep.dist.name.replace('-', '_') == 'shoulder_ros'}
    assert scripts == CONSOLE_SCRIPTS


@pytest.mark.parametrize('module', ['shoulder_ros', 'shoulder_ros.interfaces'])
def test_import_loads_no_ros(module):
    code = (
        f'import sys, {module}\n'
        "heavy = sorted(m for m in ('rclpy', 'rosbags', 'numpy', 'scipy', 'matplotlib') "
        'if m in sys.modules)\n'
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, '-c', code], env=child_env(), check=True,
                         capture_output=True, text=True)
    assert out.stdout.strip() == ''


def test_msg_definitions_from_source_tree():
    from shoulder_ros.interfaces import msg_definitions, msg_directory

    assert msg_directory() == REPO_ROOT / 'msg_defs' / 'msg'
    definitions = msg_definitions()
    assert set(definitions) == {f'shoulder_msgs/msg/{p.stem}' for p in (REPO_ROOT / 'msg_defs' / 'msg').glob('*.msg')}
    assert len(definitions) == 4
    for name, text in definitions.items():
        path = REPO_ROOT / 'msg_defs' / 'msg' / (name.rsplit('/', 1)[1] + '.msg')
        assert text == path.read_text(encoding='utf-8')


def test_colcon_install_layout(tmp_path):
    """``colcon build`` of the package gives the layout ``ros2 run`` and the share lookups need."""
    colcon = Path(sys.prefix) / 'bin' / 'colcon'
    if not colcon.exists():
        found = shutil.which('colcon')
        if found is None:
            pytest.skip('colcon is not installed')
        colcon = Path(found)
    result = subprocess.run(
        [str(colcon), '--log-base', str(tmp_path / 'log'), 'build',
         '--base-paths', str(REPO_ROOT), '--packages-select', 'shoulder_ros',
         '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, env=child_env(), capture_output=True, text=True, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    prefix = tmp_path / 'install' / 'shoulder_ros'
    for script in CONSOLE_SCRIPTS:
        assert (prefix / 'lib' / 'shoulder_ros' / script).is_file()
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    assert (index / 'shoulder_ros').is_file()
    assert (prefix / 'share' / 'shoulder_ros' / 'package.xml').is_file()
    assert (prefix / 'share' / 'shoulder_ros' / 'launch').is_dir()
    for config in (REPO_ROOT / 'config').glob('*.yaml'):
        assert (prefix / 'share' / 'shoulder_ros' / 'config' / config.name).is_file()
    for layout in LAYOUT_FILES:
        assert (prefix / 'share' / 'shoulder_ros' / 'layouts' / layout.name).is_file()

    # The installed package finds the .msg files in its own share folder.
    site_packages = next((prefix / 'lib').glob('python3.*/site-packages'))
    code = ('import shoulder_ros.interfaces as i\n'
            'print(i.__file__)\n'
            'print(i.msg_directory())\n'
            "print(len(i.msg_definitions()['shoulder_msgs/msg/StabilityEstimate']))\n")
    env = child_env(PYTHONPATH=str(site_packages))
    out = subprocess.run([sys.executable, '-c', code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, check=True).stdout.split('\n')
    assert out[0].startswith(str(site_packages))
    assert out[1] == str(prefix / 'share' / 'shoulder_ros' / 'msg_defs' / 'msg')
    assert int(out[2]) > 0


# -- the plot layouts ------------------------------------------------------------------------------
LAYOUT_FILES = sorted([*(REPO_ROOT / 'layouts').glob('*.json'), *(REPO_ROOT / 'layouts').glob('*.xml')])
PLOTJUGGLER_LAYOUT = REPO_ROOT / 'layouts' / 'shoulder_stability.plotjuggler.xml'


def _data_files():
    """setup.py's data_files, evaluated as setuptools sees them (globs relative to the repository)."""
    import ast
    import glob as globmod

    tree = ast.parse((REPO_ROOT / 'setup.py').read_text(encoding='utf-8'))
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'setup')
    node = next(k.value for k in call.keywords if k.arg == 'data_files')

    def glob(pattern):
        return [str(Path(x).relative_to(REPO_ROOT)) for x in globmod.glob(str(REPO_ROOT / pattern))]

    value = eval(compile(ast.Expression(node), 'setup.py', 'eval'),  # noqa: S307 - our own setup.py
                 {'glob': glob, 'sorted': sorted, 'package_name': 'shoulder_ros'})
    return dict(value)


def test_layouts_are_installed_with_the_package():
    files = _data_files()
    assert sorted(files['share/shoulder_ros/layouts']) == sorted(f'layouts/{p.name}' for p in LAYOUT_FILES)
    assert {p.name for p in LAYOUT_FILES} >= {'shoulder_stability.foxglove.json', PLOTJUGGLER_LAYOUT.name}


def _plotjuggler_series(path, topic, msg) -> dict:
    """Series name -> value of one decoded message, named as PlotJuggler's ROS 2 parser names them.

    Fields are joined with '/', array elements get their index in brackets (``muscles[3]/force``),
    booleans are numbers, strings are text series (kept here with their text).
    """
    out = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(f'{prefix}/{k}', v)
        elif isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                walk(f'{prefix}[{i}]', v)
        elif isinstance(value, (bool, int, float)):
            out[prefix] = float(value)
        elif isinstance(value, str):
            out[prefix] = value

    walk(topic, msg)
    return out


def test_plotjuggler_layout_plots_series_of_a_processed_bag(tmp_path):
    """Every curve of the PlotJuggler layout is a numeric series of a processed bag; muscles by position."""
    import re

    import numpy as np

    from shoulder_ros import codec
    from shoulder_ros.cli import main as cli_main
    from shoulder_ros.model import ShoulderModel

    root = ET.parse(PLOTJUGGLER_LAYOUT).getroot()
    assert root.tag == 'root' and root.find('tabbed_widget') is not None
    curves = [c.get('name') for c in root.iter('curve')]
    assert curves and all(c.startswith('/') for c in curves)
    bag = tmp_path / 'in.mcap'
    assert cli_main(['bag', 'from-motion', str(bag), '--duration', '0.3', '--rate', '20']) == 0
    assert cli_main(['bag', 'process', str(bag), '-o', str(tmp_path / 'out'), '--no-progress']) == 0
    from rosbags.rosbag2 import Reader

    series = {}
    with Reader(tmp_path / 'out') as reader:
        for conn, _, raw in reader.messages():
            if conn.topic in series:
                continue
            series[conn.topic] = _plotjuggler_series(None, conn.topic,
                                                     codec.plain(codec.deserialize(raw, conn.msgtype)))
    flat = {k: v for s in series.values() for k, v in s.items()}
    for name in curves:
        assert name in flat, name
        assert isinstance(flat[name], float), name  # a numeric series, plottable
    # the contact force, the muscle forces, the margin and capacity, the flag
    for needed in ('/glenohumeral/contact_force/wrench/force/x', '/stability/anterior_margin',
                   '/stability/anterior_capacity_used', '/anterior_instability/data'):
        assert needed in curves
    # each muscle curve is at the position of the muscle its comment names, in the bag as in the model
    names = ShoulderModel.from_config().muscle_names
    text = PLOTJUGGLER_LAYOUT.read_text(encoding='utf-8')
    pairs = re.findall(r'<!-- muscles\[(\d+)\]: (\w+) -->\s*<curve name="/glenohumeral/muscle_forces/muscles\[(\d+)\]/force"',
                       text)
    assert len(pairs) == len(names) == len([c for c in curves if '/muscles[' in c])
    for i, name, j in pairs:
        assert i == j and names[int(i)] == name == flat[f'/glenohumeral/muscle_forces/muscles[{i}]/name'], (i, name)
    assert np.isfinite([flat[c] for c in curves]).all()
