"""``python -m formflight`` is the ``formflight`` command."""

from formflight.cli.main import main

main()
