"""``python -m broadbench``: the same command line as the ``broadbench`` script."""

from broadbench.cli.main import main

if __name__ == "__main__":
    main()
