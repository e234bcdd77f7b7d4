"""Hostile file and spec names: each tries to end a string, a docstring or a comment, start
a slugs section, run a command, or hide text behind bidirectional controls."""

from __future__ import annotations

HOSTILE_NAMES: tuple[str, ...] = (
    'x"""; import os; os.system("touch PWNED"); """',
    "x'''; import os; os.system('touch PWNED'); '''",
    "a\n[SYS_LIVENESS]\nFALSE\n",
    "a\r\n[ENV_TRANS]\r\nFALSE",
    "back\\slash\\",
    "tab\there",
    "hash # noqa: E501 type: ignore",
    "{braces}{0}{name!r}",
    "$(touch PWNED)`touch PWNED`",
    "bidi\u202eevil\u2066x\u2069",
    "line\u2028sep\u2029para\x85nel",
    "-leading-dash",
    "quote\"s'ingle",
    "\\N{LATIN SMALL LETTER A}\\x41",
    "ümlaut-naïve-日本",
    "\x1b[31mred\x1b[0m",
    "\x7fdel\x01ctl",
    "]] [[ section",
)
