import sys

from lenscope.cli import main

sys.exit(main())
