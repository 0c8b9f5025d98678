"""`python -m dgail` runs the same Typer app as the `dgail` console script (its entry point).

The CLI is the repository's cli/ folder, installed as the package dgail_cli (pyproject.toml).
Where this dgail package lies in a checkout (beside pyproject.toml and cli/), that cli/ is the one
run: `PYTHONPATH=WORKTREE python -m dgail` runs a worktree's CLI with the worktree's dgail, not
the CLI an editable install maps dgail_cli to."""

import importlib.util
import sys
from pathlib import Path


def _cli_beside_this_dgail() -> None:
    root = Path(__file__).resolve().parent.parent
    folder = root / "cli"
    if "dgail_cli" in sys.modules or not ((root / "pyproject.toml").is_file()
                                          and (folder / "main.py").is_file()):
        return  # installed (a wheel): dgail_cli lies beside dgail in site-packages
    spec = importlib.util.spec_from_file_location("dgail_cli", folder / "__init__.py",
                                                  submodule_search_locations=[str(folder)])
    module = importlib.util.module_from_spec(spec)
    sys.modules["dgail_cli"] = module
    spec.loader.exec_module(module)


_cli_beside_this_dgail()

from dgail_cli.main import main  # noqa: E402

if __name__ == "__main__":
    main()
