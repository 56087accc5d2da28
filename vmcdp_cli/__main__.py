"""``python -m vmcdp_cli``: the ``vmcdp`` command."""

from .cli import main

if __name__ == "__main__":
    main()
