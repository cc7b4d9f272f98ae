"""``python -m train.compare``: :func:`train.compare.job.main`."""
import sys

from train.compare.job import main

sys.exit(main())
