"""`python -m dgail` runs the same Typer app as the `dgail` console script."""

from cli.main import main

if __name__ == "__main__":
    main()
