"""``python -m pgv`` runs the same command line as ``pgv``."""

from pgv.cli.launch import main

if __name__ == "__main__":
    main()
