"""`python -m semsight_bench` is the same as the `semsight-bench` console script."""

from semsight_bench.cli import main

raise SystemExit(main())
