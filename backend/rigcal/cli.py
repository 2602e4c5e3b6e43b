"""The `rigcal` command: serve the app, or migrate the database."""

import argparse
import sys
from pathlib import Path

from rigcal.config import Settings


def _settings_from(args: argparse.Namespace) -> Settings:
    overrides = {k: v for k, v in (("host", getattr(args, "host", None)), ("port", getattr(args, "port", None)),
                                   ("rig_config", getattr(args, "rig", None))) if v is not None}
    return Settings(**overrides)


def serve(args: argparse.Namespace) -> int:
    """Start the HTTP server on the configured rig."""
    import uvicorn

    from rigcal.main import create_app

    settings = _settings_from(args)
    if settings.rig_config is not None:
        from rigcal.devices.rigfile import parse_rig_file
        from rigcal.errors import ValidationError

        try:
            parse_rig_file(path=settings.rig_config)  # a wrong field is one line here, not a lifespan traceback
        except ValidationError as exc:
            print(f"rigcal: {exc.message}", file=sys.stderr)
            return 2
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info")
    return 0


def migrate(args: argparse.Namespace) -> int:
    """Apply every database migration."""
    from rigcal.storage.db import upgrade_database

    settings = _settings_from(args)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade_database(url=settings.resolved_database_url())
    print(f"database at head: {settings.resolved_database_url()}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the `rigcal` command."""
    parser = argparse.ArgumentParser(prog="rigcal", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p_serve = sub.add_parser("serve", help="start the web app and REST API")
    p_serve.add_argument("--host", help="bind address (default 127.0.0.1)")
    p_serve.add_argument("--port", type=int, help="port (default 8000)")
    p_serve.add_argument("--rig", type=Path, help="rig configuration TOML (default: the virtual rig)")
    p_serve.set_defaults(func=serve)
    p_migrate = sub.add_parser("migrate", help="upgrade the database to the newest schema")
    p_migrate.set_defaults(func=migrate)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
