"""The numerical core must not pull in the web stack (docs/architecture.md).

The import-linter contract in pyproject.toml (``make lint``) forbids such imports in the source;
this test imports every module and looks at what was loaded, so it also catches an import made
at run time or through a third-party package.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

FORBIDDEN = ("fastapi", "pydantic", "sqlalchemy")


def test_importing_every_cdpr_module_loads_no_web_framework() -> None:
    script = textwrap.dedent(
        """
        import importlib, json, pkgutil, sys
        import cdpr
        names = ["cdpr"]
        for info in pkgutil.walk_packages(cdpr.__path__, prefix="cdpr."):
            importlib.import_module(info.name)
            names.append(info.name)
        loaded = sorted({m.split(".")[0] for m in sys.modules})
        print(json.dumps({"modules": names, "loaded": loaded}))
        """
    )
    completed = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=False
    )
    assert completed.returncode == 0, completed.stderr
    import json

    report = json.loads(completed.stdout.strip().splitlines()[-1])
    leaked = [name for name in FORBIDDEN if name in report["loaded"]]
    assert not leaked, f"importing {report['modules']} loaded {leaked}"
    # the modules the contract names must be among those imported once they exist
    assert "cdpr.robot" in report["modules"]
