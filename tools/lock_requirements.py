#!/usr/bin/env python3
"""Write requirements/constraints.txt: the exact versions pip installed into this venv.

The Makefile installs requirements/*.txt with `-c requirements/constraints.txt`, so every set-up
resolves the same versions. After changing requirements/*.txt, `make constraints` installs them
into .venv without the old constraints and then runs this script with the venv's interpreter;
run `make test` afterwards.
Distributions that pip did not install itself (metadata bundled inside the ROS wheels, the
colcon-built shoulder_msgs) and editable installs are left out.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

OUTPUT = Path(__file__).resolve().parent.parent / 'requirements' / 'constraints.txt'
SKIP = {'pip', 'setuptools', 'wheel'}

HEADER = """\
# Exact versions of everything pip installs from requirements/*.txt, written by
# tools/lock_requirements.py (`make constraints`). Do not edit by hand.
"""


def main() -> int:
    report = json.loads(subprocess.run(
        [sys.executable, '-m', 'pip', 'inspect'], check=True, capture_output=True, text=True,
    ).stdout)
    pins = []
    for dist in report['installed']:
        name = dist['metadata']['name']
        if dist.get('installer') != 'pip' or dist.get('direct_url') or name.lower() in SKIP:
            continue
        pins.append(f"{name}=={dist['metadata']['version']}")
    OUTPUT.write_text(HEADER + ''.join(p + '\n' for p in sorted(pins, key=str.lower)),
                      encoding='utf-8')
    print(f'lock_requirements: {len(pins)} pins written to {OUTPUT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
