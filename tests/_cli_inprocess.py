"""Run ``ipmc``'s console entry point in this process (shared by the CLI tests)."""

from __future__ import annotations


def cli(args: list[str], capsys) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``ipmc ARGS``, run by :func:`ipmc.cli.main` with pytest's
    ``capsys`` capturing its output; a normal return is exit code 0."""
    from ipmc.cli import main

    try:
        main(args)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err
