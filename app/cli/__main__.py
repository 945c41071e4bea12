from tpfc.app.cli import main

raise SystemExit(main())
