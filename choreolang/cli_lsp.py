"""`choreo lsp`: run the language server on standard input and output."""

from __future__ import annotations

import argparse


def add_parser(commands: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register the `lsp` subcommand on the `choreo` subparsers."""
    lsp = commands.add_parser(
        "lsp",
        help="run the language server (LSP over stdio) for editors",
        description="Run the choreo language server, speaking LSP on standard input and output: "
        "diagnostics while typing, hover, completion, go to definition, formatting and the "
        "outline. Editors start it; it is not meant to be run by hand.",
    )
    # editors' LSP clients (vscode-languageclient among them) pass --stdio; it is the only
    # transport, so the flag is accepted and changes nothing
    lsp.add_argument("--stdio", action="store_true", help="talk over stdin/stdout (the default)")
    lsp.set_defaults(handler=_run_lsp)


def _run_lsp(args: argparse.Namespace) -> int:
    from choreolang.lsp import serve_stdio

    serve_stdio()
    return 0
