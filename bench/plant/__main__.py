from bench.plant.process import main

raise SystemExit(main())
