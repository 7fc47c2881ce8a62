#!/usr/bin/env python3
"""Build the shoulder_msgs interface package (msg_defs/) with colcon against a venv of ROS 2 wheels.

Run it with the venv's own interpreter, which is the prefix the package is built against and
installed into:

    .venv/bin/python tools/build_msgs.py

Two things make a rosidl build work from the PyPI wheels:

1. The wheels' exported CMake files (``<prefix>/share/**/*.cmake``) hard-code the Python and
   numpy include directories of the machine the wheels were built on (for example
   ``/opt/python/cp311-cp311/include/python3.11``). They are rewritten here, in place and
   idempotently, to this interpreter's include directory and ``numpy.get_include()``.
2. ``AMENT_PREFIX_PATH`` and ``CMAKE_PREFIX_PATH`` must name the venv, and CMake must use the
   venv's Python.

How the built package is found at run time, with no ``source`` step
--------------------------------------------------------------------
The ROS wheels ship a start-up hook (the ``ros_wheels_bootstrapper`` package, loaded from a .pth
file in site-packages). When any interpreter of the venv starts, the hook puts ``<sys.prefix>/lib``
and every ``site-packages/ros_*.libs`` directory on ``LD_LIBRARY_PATH`` and re-executes the
interpreter once. The wheels install their own message libraries in ``<sys.prefix>/lib``, their
Python packages in site-packages and their CMake and ament index files in ``<sys.prefix>/share``:
the venv is itself a merged ROS install prefix.

shoulder_msgs is therefore installed into that same prefix: ``colcon build --merge-install
--install-base <venv>``. Its libraries land in ``<venv>/lib`` (already on the hook's
``LD_LIBRARY_PATH``; rosidl's type-support dispatch finds the fastrtps and introspection
libraries by searching ``LD_LIBRARY_PATH``, so an rpath alone would not do), its Python package
lands in ``<venv>/lib/pythonX.Y/site-packages`` (already on ``sys.path``, no .pth file needed)
and its share files next to the wheels' own in ``<venv>/share`` (found through the venv's ament
index). Every ``.venv/bin/python``, console script and subprocess of the venv can then import
shoulder_msgs and use it over DDS. colcon's build and log trees stay under ``build/msgs``.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent

# A path of a Python include directory (``.../include/python3.11``) or of numpy's C headers
# (``.../numpy/_core/include`` for numpy 2, ``.../numpy/core/include`` for numpy 1), as written
# inside CMake strings: delimited by quotes, semicolons or whitespace.
_PYTHON_INCLUDE_RE = re.compile(r'(?<![^\s";(])(/[^\s";()]*?/include/python3\.\d+)(?=[\s";)]|$)')
_NUMPY_INCLUDE_RE = re.compile(
    r'(?<![^\s";(])(/[^\s";()]*?/numpy/(?:_core|core)/include)(?=[\s";)]|$)'
)


class BuildError(Exception):
    """The interface package could not be built."""


def rewrite_include_paths(text: str, python_include: str, numpy_include: str) -> str:
    """Return ``text`` with foreign Python and numpy include directories replaced.

    A path is foreign when it differs from the wanted one and does not exist on this machine;
    existing paths are left alone, so a second pass changes nothing.
    """

    def replacer(wanted: str):
        def replace(match: re.Match[str]) -> str:
            found = match.group(1)
            if found == wanted or os.path.isdir(found):
                return found
            return wanted

        return replace

    text = _PYTHON_INCLUDE_RE.sub(replacer(python_include), text)
    return _NUMPY_INCLUDE_RE.sub(replacer(numpy_include), text)


def rewrite_cmake_files(prefix: Path, python_include: str, numpy_include: str) -> list[Path]:
    """Rewrite the include directories in every ``prefix/share/**/*.cmake`` file.

    Returns the files that changed. Files are replaced atomically.
    """
    changed = []
    share = prefix / 'share'
    if not share.is_dir():
        raise BuildError(f'{share} does not exist: is {prefix} a venv with the ROS 2 wheels?')
    for path in sorted(share.rglob('*.cmake')):
        if not path.is_file():
            continue
        text = path.read_text(encoding='utf-8')
        new = rewrite_include_paths(text, python_include, numpy_include)
        if new != text:
            tmp = path.with_name(path.name + '.tmp')
            tmp.write_text(new, encoding='utf-8')
            os.replace(tmp, path)
            changed.append(path)
    return changed


def numpy_include_dir() -> str:
    try:
        import numpy
    except ImportError as err:
        raise BuildError('numpy is not installed in this interpreter') from err
    return numpy.get_include()


def build_environment(prefix: Path) -> dict[str, str]:
    """Environment for colcon: the venv as the only ament and CMake prefix."""
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = str(prefix)
    env['CMAKE_PREFIX_PATH'] = str(prefix)
    env['PATH'] = os.pathsep.join([str(prefix / 'bin'), env.get('PATH', '')])
    env.pop('COLCON_PREFIX_PATH', None)
    return env


def colcon_command(prefix: Path, source: Path, build_base: Path) -> list[str]:
    colcon = prefix / 'bin' / 'colcon'
    if not colcon.exists():
        raise BuildError(f'{colcon} not found: install requirements/ros.txt into {prefix}')
    return [
        str(colcon),
        '--log-base', str(build_base / 'log'),
        'build',
        '--base-paths', str(source),
        '--build-base', str(build_base / 'build'),
        '--install-base', str(prefix),
        '--merge-install',
        '--cmake-args',
        f'-DPython3_EXECUTABLE={prefix / "bin" / "python"}',
        '-DBUILD_TESTING=OFF',
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument(
        '--source', type=Path, default=REPO_ROOT / 'msg_defs',
        help='folder holding the interface package (default: msg_defs)',
    )
    parser.add_argument(
        '--build-base', type=Path, default=REPO_ROOT / 'build' / 'msgs',
        help="colcon's build and log folders go here (default: build/msgs)",
    )
    parser.add_argument(
        '--rewrite-only', action='store_true',
        help='only rewrite the CMake include paths, do not build',
    )
    args = parser.parse_args(argv)

    prefix = Path(sys.prefix)
    if sys.prefix == sys.base_prefix:
        print(f'build_msgs: {sys.executable} is not a venv interpreter; '
              'run it with .venv/bin/python', file=sys.stderr)
        return 2
    try:
        python_include = sysconfig.get_paths()['include']
        numpy_include = numpy_include_dir()
        changed = rewrite_cmake_files(prefix, python_include, numpy_include)
        print(f'build_msgs: rewrote include paths in {len(changed)} CMake files '
              f'under {prefix / "share"}')
        if args.rewrite_only:
            return 0
        if shutil.which('cmake') is None:
            raise BuildError('cmake not found on PATH (Debian: apt-get install cmake g++)')
        source = args.source.resolve()
        if not (source / 'package.xml').is_file():
            raise BuildError(f'{source} holds no package.xml')
        build_base = args.build_base.resolve()
        build_base.mkdir(parents=True, exist_ok=True)
        cmd = colcon_command(prefix, source, build_base)
        result = subprocess.run(cmd, env=build_environment(prefix), cwd=build_base, check=False)
        if result.returncode != 0:
            raise BuildError(f'colcon build failed with exit code {result.returncode}; '
                             f'logs in {build_base / "log"}')
    except BuildError as err:
        print(f'build_msgs: {err}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
