"""``python -m epiopt``: the ``epiopt`` command (:func:`epiopt.cli.main`)."""

import sys

from .cli import main

if __name__ == "__main__":  # importing the module (the API reference does) runs nothing
    sys.exit(main())
