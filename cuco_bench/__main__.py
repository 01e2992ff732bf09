from cuco_bench.cli import main

raise SystemExit(main())
