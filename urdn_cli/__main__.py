"""``python -m urdn_cli`` runs the command line (also under ``torchrun``)."""

from urdn_cli.cli.main import main

if __name__ == "__main__":
    main()
