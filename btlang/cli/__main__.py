from btlang.cli.app import run

raise SystemExit(run())
