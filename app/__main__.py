from fissure.app.cli.main import main

raise SystemExit(main())
