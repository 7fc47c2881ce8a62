"""The import rules of docs/architecture.md, checked on the source of every module.

Every module of the package is parsed with :mod:`ast` (no import is executed) and every import it
makes is collected: at the top, inside functions, under ``TYPE_CHECKING``, and
``importlib.import_module`` of a literal name. Each module belongs to one layer
(:func:`layer_of`; a new module that fits none fails :func:`test_every_module_has_a_layer`), and
each layer may import only what :data:`RULES` allows.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = REPO_ROOT / 'shoulder_ros'

#: third-party packages the numerical core may import (besides the standard library)
CORE_THIRD_PARTY = frozenset({'numpy', 'scipy', 'osqp', 'daqp', 'numba', 'yaml'})
#: ROS Python packages (anything that needs a ROS build or install); message packages are also
#: recognised by their suffix (:func:`is_ros`)
ROS_PACKAGES = frozenset({'rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'rosidl_parser', 'rosidl_generator_py',
                          'ament_index_python', 'launch', 'launch_ros', 'rosgraph_msgs', 'builtin_interfaces',
                          'rmw', 'rpyutils', 'message_filters', 'tf2_ros', 'ros2cli'})
ROS_SUFFIXES = ('_msgs', '_srvs', '_interfaces', '_actions')

#: the ROS-free runtime layer between the core and the adapters (top-level modules of the package)
RUNTIME_MODULES = frozenset({'shoulder_ros', 'shoulder_ros.runtime', 'shoulder_ros.outputs', 'shoulder_ros.codec',
                             'shoulder_ros.interfaces', 'shoulder_ros.table', 'shoulder_ros.progress',
                             'shoulder_ros.motions', 'shoulder_ros.motion_files', 'shoulder_ros.interrupts'})
#: the package that writes the Markdown of docs/validation.md, outside the runtime package
#: (tools/validation_report/, imported by tools/validate.py alone)
REPORT_PACKAGE = 'validation_report'
REPORT_DIR = REPO_ROOT / 'tools' / REPORT_PACKAGE
#: the benchmarks, outside the package: run as scripts (``shoulder-stability bench`` runs
#: benchmarks/suite.py in a child process), never imported by the package; they import each
#: other by file name, so each file's name is a module name the package must not import
BENCHMARKS_DIR = REPO_ROOT / 'benchmarks'
BENCHMARK_MODULES = frozenset({'benchmarks'} | {p.stem for p in BENCHMARKS_DIR.glob('*.py')})
#: modules of the package that still define Markdown tables, and why
MARKDOWN_ALLOWED = {
    # the moment-arm tables are shared by docs/validation.md and docs/anatomy.md (tools/derive_anatomy.py)
    'shoulder_ros.validation.moment_arms',
}
#: imports across the layers that docs/architecture.md names as the exceptions, with the reason
EXCEPTIONS = {
    # reading an OpenSim .mot of the reference model needs the model itself (OpenSim optional)
    ('shoulder_ros.motion_files', 'shoulder_ros.validation.opensim_reference'),
}


def is_ros(name: str) -> bool:
    top = name.split('.')[0]
    return top in ROS_PACKAGES or top.endswith(ROS_SUFFIXES)


def is_stdlib(name: str) -> bool:
    return name.split('.')[0] in sys.stdlib_module_names


def layer_of(module: str) -> str | None:
    """``core``, ``runtime``, ``node``, ``bag``, ``commands``, ``analysis`` or None."""
    parts = module.split('.')
    if parts[0] != 'shoulder_ros':
        return None
    if module in RUNTIME_MODULES:
        return 'runtime'
    sub = parts[1] if len(parts) > 1 else ''
    if sub == 'model':
        return 'core'
    if sub in ('node', 'bag'):
        return sub
    if sub in ('commands', 'cli'):
        return 'commands'
    if sub in ('validation', 'figures'):
        return 'analysis'
    return None


#: layer -> the package layers it may import (its own included)
RULES = {
    'core': {'core'},
    'runtime': {'core', 'runtime'},
    'node': {'core', 'runtime', 'node'},
    'bag': {'core', 'runtime', 'bag'},
    'commands': {'core', 'runtime', 'node', 'bag', 'commands', 'analysis'},
    'analysis': {'core', 'runtime', 'analysis'},
}
#: layers that must not import ROS packages (rclpy, message packages)
ROS_FREE = {'core', 'runtime', 'analysis'}


@dataclass(frozen=True)
class Import:
    name: str
    line: int


def module_name(path: Path, root: Path = REPO_ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def imports_of(source: str, module: str, is_package: bool, known: frozenset = frozenset()) -> list[Import]:
    """Every module ``source`` imports, relative imports resolved against ``module``.

    ``from pkg import name`` counts as an import of ``pkg.name`` when that is a module in
    ``known``, else of ``pkg``.
    """
    package = module if is_package else module.rpartition('.')[0]
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.extend(Import(a.name, node.lineno) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')
                base = base[:len(base) - (node.level - 1)]
                target = '.'.join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for alias in node.names:
                sub = f'{target}.{alias.name}'
                found.append(Import(sub if sub in known else target, node.lineno))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == 'import_module' and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            found.append(Import(node.args[0].value, node.lineno))
    return found


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE_DIR.rglob('*.py'))}


MODULES = package_modules()
KNOWN = frozenset(MODULES)


def violations(module: str, source: str, is_package: bool) -> list[str]:
    """The rule violations of one module's imports (empty: it keeps the rules)."""
    layer = layer_of(module)
    bad = []
    for imp in imports_of(source, module, is_package, KNOWN):
        where = f'{module}:{imp.line} imports {imp.name}'
        if (module, imp.name) in EXCEPTIONS or imp.name == '__future__':
            continue
        target = layer_of(imp.name)
        top = imp.name.split('.')[0]
        if top in (REPORT_PACKAGE, 'tools'):
            bad.append(f'{where}: the report generators are for tools/validate.py alone')
            continue
        if top in BENCHMARK_MODULES:
            bad.append(f'{where}: the benchmarks (benchmarks/) are run by `shoulder-stability bench`, '
                       'not imported by the package')
            continue
        if top == 'shoulder_ros':
            if target is not None and target not in RULES[layer]:
                bad.append(f'{where}: the {layer} layer may not import the {target} layer')
            continue
        if layer == 'core' and not (is_stdlib(imp.name) or imp.name.split('.')[0] in CORE_THIRD_PARTY):
            bad.append(f'{where}: the core imports only the standard library and '
                       + ', '.join(sorted(CORE_THIRD_PARTY)))
        elif layer in ROS_FREE and is_ros(imp.name):
            bad.append(f'{where}: the {layer} layer imports no ROS package')
    return bad


def test_every_module_has_a_layer():
    assert MODULES, PACKAGE_DIR
    unplaced = [m for m in MODULES if layer_of(m) is None]
    assert not unplaced, f'modules without a layer (give them one in docs/architecture.md and here): {unplaced}'


@pytest.mark.parametrize('module', sorted(MODULES))
def test_imports_keep_the_layer_rules(module):
    path = MODULES[module]
    assert violations(module, path.read_text(encoding='utf-8'), path.name == '__init__.py') == []


def test_the_exceptions_are_still_needed():
    """An exception that no module uses any more is removed from the list (and the document)."""
    for module, target in EXCEPTIONS:
        path = MODULES[module]
        names = {i.name for i in imports_of(path.read_text(encoding='utf-8'), module, False, KNOWN)}
        assert target in names, (module, target)


@pytest.mark.parametrize('module, source, fragment', [
    ('shoulder_ros.model.core', 'import rclpy\n', 'the core imports only'),
    ('shoulder_ros.model.core', 'def f():\n    from rosbags.typesys import Stores\n', 'the core imports only'),
    ('shoulder_ros.model.core', 'from sensor_msgs.msg import JointState\n', 'the core imports only'),
    ('shoulder_ros.model.stream', 'from ..node import params\n', 'the core layer may not import the node layer'),
    ('shoulder_ros.model.stream', 'from .. import outputs\n', 'the core layer may not import the runtime layer'),
    ('shoulder_ros.node.messages', 'from ..bag.codec import typestore\n', 'node layer may not import the bag'),
    ('shoulder_ros.bag.process', 'from ..node.params import PARAMS\n', 'bag layer may not import the node'),
    ('shoulder_ros.bag.process', 'from shoulder_ros.node import params\n', 'bag layer may not import the node'),
    ('shoulder_ros.runtime', 'import importlib\nimportlib.import_module("rclpy")\n', 'imports no ROS package'),
    ('shoulder_ros.outputs', 'from std_msgs.msg import Bool\n', 'imports no ROS package'),
    ('shoulder_ros.runtime', 'from .commands import bag\n', 'runtime layer may not import the commands'),
    ('shoulder_ros.commands.bag', 'from validation_report import report\n', 'for tools/validate.py alone'),
    ('shoulder_ros.model.core', 'def f():\n    import tools.validation_report.modes_page\n', 'for tools/validate.py alone'),
    ('shoulder_ros.validation.modes', 'from validation_report.findings_page import x\n', 'for tools/validate.py alone'),
    ('shoulder_ros.validation.runs', 'from ..bag import process\n', 'analysis layer may not import the bag'),
    ('shoulder_ros.commands.bench', 'def f():\n    import suite\n', 'benchmarks (benchmarks/) are run by'),
    ('shoulder_ros.runtime', 'from core import bench_core\n', 'benchmarks (benchmarks/) are run by'),
    ('shoulder_ros.motions', 'from _common import percentiles\n', 'benchmarks (benchmarks/) are run by'),
    ('shoulder_ros.commands.bench', 'import importlib\nimportlib.import_module("benchmarks.suite")\n',
     'benchmarks (benchmarks/) are run by'),
])
def test_a_broken_rule_is_found(module, source, fragment):
    found = violations(module, source, False)
    assert len(found) == 1 and fragment in found[0], found


def test_the_benchmarks_live_outside_the_package():
    """The benchmarks are the scripts of benchmarks/ (with their shared _common.py), run by
    ``shoulder-stability bench`` through benchmarks/suite.py; the package holds none of them."""
    assert {'_common', 'suite', 'core', 'batch', 'bag_throughput', 'live_latency', 'baselines'} <= BENCHMARK_MODULES
    assert 'shoulder_ros.benchmarks' not in MODULES and not (PACKAGE_DIR / 'benchmarks').exists()
    defined = {m: [n.name for n in ast.walk(ast.parse(p.read_text(encoding='utf-8')))
                   if isinstance(n, ast.FunctionDef) and n.name.startswith('bench_')]
               for m, p in MODULES.items()}
    assert not any(defined.values()), {m: f for m, f in defined.items() if f}


def test_relative_imports_resolve_to_modules():
    got = imports_of('from . import codec\nfrom ..model import core\nfrom .messages import x\n',
                     'shoulder_ros.node.stability_node', False, KNOWN)
    assert [i.name for i in got] == ['shoulder_ros.node', 'shoulder_ros.model.core',
                                     'shoulder_ros.node.messages']
    got = imports_of('from . import codec\n', 'shoulder_ros', True, KNOWN)
    assert [i.name for i in got] == ['shoulder_ros.codec']


def test_the_page_generators_live_outside_the_package():
    """docs/validation.md's text is written by tools/validation_report/, which tools/validate.py imports;
    the package defines no Markdown generator of its own (but for the listed shared tables)."""
    assert (REPORT_DIR / '__init__.py').is_file() and (REPORT_DIR / 'report.py').is_file()
    validate = (REPO_ROOT / 'tools' / 'validate.py').read_text(encoding='utf-8')
    assert any(i.name.split('.')[0] == REPORT_PACKAGE for i in imports_of(validate, 'validate', False))
    defined = {}
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.FunctionDef) and node.name.endswith('_markdown'):
                defined.setdefault(module, []).append(node.name)
    assert set(defined) <= MARKDOWN_ALLOWED, {m: f for m, f in defined.items() if m not in MARKDOWN_ALLOWED}
    for module in MARKDOWN_ALLOWED:
        assert module in defined, f'{module} defines no Markdown any more: drop it from MARKDOWN_ALLOWED'


def test_the_core_finds_an_ament_install_s_config_without_ros(tmp_path):
    """Installed by colcon (no source tree beside the package), the core finds its model files in
    the share folder of the ament prefix that lists the package, without importing ROS."""
    import os
    import shutil
    import subprocess

    if (Path(sys.prefix) / 'share' / 'shoulder_ros' / 'config' / 'model.yaml').is_file():
        pytest.skip(f'{sys.prefix} holds installed data files of shoulder_ros, which come before an ament prefix')
    site = tmp_path / 'site'
    shutil.copytree(PACKAGE_DIR / 'model', site / 'shoulder_ros' / 'model',
                    ignore=shutil.ignore_patterns('__pycache__'))
    (site / 'shoulder_ros' / '__init__.py').write_text('', encoding='utf-8')
    prefix = tmp_path / 'install'
    index = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
    index.mkdir(parents=True)
    (index / 'shoulder_ros').write_text('', encoding='utf-8')
    shutil.copytree(REPO_ROOT / 'config', prefix / 'share' / 'shoulder_ros' / 'config')
    other = tmp_path / 'other'  # a prefix of another package comes first
    (other / 'share').mkdir(parents=True)
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    env.update(PYTHONPATH=str(site), AMENT_PREFIX_PATH=os.pathsep.join([str(other), str(prefix)]))
    code = ('import sys\n'
            'from shoulder_ros.model.config import config_dir\n'
            'from shoulder_ros.model import ShoulderModel\n'
            'import shoulder_ros\n'
            'print(shoulder_ros.__file__)\n'
            'print(config_dir())\n'
            'print(len(ShoulderModel.from_config().muscle_names))\n'
            "print(','.join(m for m in ('ament_index_python', 'rclpy') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, '-c', code], env=env, cwd=tmp_path, capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[0].startswith(str(site)), out
    assert out[1] == str(prefix / 'share' / 'shoulder_ros' / 'config')
    assert int(out[2]) > 0 and out[3] == ''
    env['AMENT_PREFIX_PATH'] = str(other)
    failed = subprocess.run([sys.executable, '-c', code], env=env, cwd=tmp_path, capture_output=True, text=True)
    assert failed.returncode != 0 and 'cannot find the default model file model.yaml' in failed.stderr
