"""``python -m vmcdp_cli.cli``: the ``vmcdp`` command."""

from vmcdp_cli.cli.app import main

if __name__ == "__main__":
    main()
