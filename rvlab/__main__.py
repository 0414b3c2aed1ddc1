from rvlab.cli import main

raise SystemExit(main())
