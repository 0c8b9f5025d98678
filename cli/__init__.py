"""The dgail command line (Typer), a thin shell over the dgail library."""
