"""Shared click plumbing for the project's command-line tools."""

from __future__ import annotations

import functools

import click


class InputError(click.ClickException):
    """Bad user input: one line on stderr, exit status 2 (like click's usage errors)."""

    exit_code = 2

    def format_message(self) -> str:
        return self.message


def _first_line(error: BaseException) -> str:
    return str(error).splitlines()[0] if str(error) else type(error).__name__


def user_errors(fn):
    """Bad input (``ValueError``: our manifest/asset/config errors, missing or forbidden
    files) -> one line, exit 2; other I/O failures (a full disk) -> one line, exit 1."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ValueError, FileNotFoundError, PermissionError) as error:
            raise InputError(_first_line(error)) from error
        except OSError as error:
            raise click.ClickException(_first_line(error)) from error

    return wrapper


def split_names(value: str, valid: list[str], param_hint: str) -> tuple[str, ...]:
    """Parse ``a,b`` or ``all`` against ``valid`` names; unknown names list the valid ones."""
    names = valid if value == "all" else [v.strip() for v in value.split(",") if v.strip()]
    unknown = [n for n in names if n not in valid]
    if unknown or not names:
        raise click.BadParameter(
            f"Unknown value {', '.join(unknown) or repr(value)}. Valid values are: all, {', '.join(valid)}",
            param_hint=param_hint,
        )
    return tuple(names)


def parse_assignments(values, param_hint: str) -> dict:
    """``FIELD=VALUE`` options -> {field: value}, each value parsed as JSON when it is JSON
    (``4``, ``true``, ``[1, 2]``) and kept as text otherwise."""
    import json

    options = {}
    for item in values:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise click.BadParameter(f"expected FIELD=VALUE, got {item!r}", param_hint=param_hint)
        try:
            options[key.strip()] = json.loads(text)
        except json.JSONDecodeError:
            options[key.strip()] = text
    return options
