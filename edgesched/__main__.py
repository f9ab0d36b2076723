"""``python -m edgesched`` = the ``edgesched`` command."""
from edgesched.cli import main

main()
