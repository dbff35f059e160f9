"""The ``urdn`` command line: thin typer wrappers over the library, one module per command group."""
