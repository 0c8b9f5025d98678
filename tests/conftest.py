import pytest
from typer.testing import CliRunner

from cli.main import app


@pytest.fixture
def cli():
    """Invoke the real `dgail` Typer app; returns the click Result."""
    runner = CliRunner()

    def invoke(*args):
        return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)

    return invoke
