import sys

from viewer.play import main

sys.exit(main())
