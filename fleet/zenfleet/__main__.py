import sys

from zenfleet.cli import main

sys.exit(main(sys.argv[1:]))
