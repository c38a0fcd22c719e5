"""The command line (typer and rich are imported only here)."""
